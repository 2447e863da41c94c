"""Does the host stall this machine? A SCHED_FIFO 99 thread pinned to each CPU sleeps 1 ms at a
time for --seconds and records every wake-up gap over 5 ms, with the steal time the CPU
reported over it (/proc/stat). Nothing in this guest can hold a pinned FIFO 99 thread off
its CPU for long, so a long gap is the hypervisor's (or, if tracing shows SCHED_FIFO threads
preempted by normal ones, the kernel's fair-server / RT throttling).

--burn N adds N normal-priority busy loops: a load that cannot delay a FIFO 99 thread in
the guest. Run it alone (quiet host), with --burn 2, and next to the graph
(`bench_graph.py`) to tell the causes apart. Needs root (SCHED_FIFO; tracing if available).

--empty-loop S then runs, for S seconds, the plant's 1 kHz deadline loop (the nodes'
DeadlineLoop, at the plant's SCHED_FIFO 85, without catching up) with nothing to do, in a
process of its own: its cycles on time (started within half a period of the deadline) are
the most a Python 1 kHz loop gets on this host, whatever the graph does. Compare them with
the plant's on_time_fraction in `bench_graph.py`, measured in the same hour.
Usage: python bench/bench_host_stalls.py [--seconds 60] [--burn 0] [--empty-loop 0]
"""
import argparse
import multiprocessing
import os
import threading
import time

TRACING = '/sys/kernel/debug/tracing'
RT_PREEMPTED = 'prev_prio < 100 && next_prio >= 100 && prev_state == 0'


def steal_ms(cpu):
    with open('/proc/stat') as f:
        for line in f:
            if line.startswith(f'cpu{cpu} '):
                return 10 * int(line.split()[8])      # USER_HZ = 100
    return 0


def probe(cpu, until, out):
    os.sched_setaffinity(0, {cpu})
    os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(99))
    last, s0, gaps = time.monotonic(), steal_ms(cpu), []
    while last < until:
        time.sleep(0.001)
        now, s1 = time.monotonic(), steal_ms(cpu)
        if now - last > 0.005:
            gaps.append((now - until, 1e3 * (now - last), s1 - s0))
        last, s0 = now, s1
    out[cpu] = gaps


def burn(seconds):
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        pass


def _trace(path, text):
    try:
        with open(f'{TRACING}/{path}', 'w') as f:
            f.write(text)
        return True
    except OSError:
        return False


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument('--seconds', type=float, default=60.0)
    ap.add_argument('--burn', type=int, default=0)
    ap.add_argument('--empty-loop', type=float, default=0.0, metavar='S')
    args = ap.parse_args()
    cpus = sorted(os.sched_getaffinity(0))
    burners = [multiprocessing.Process(target=burn, args=(args.seconds,))
               for _ in range(args.burn)]
    tracing = (_trace('events/sched/sched_switch/filter', RT_PREEMPTED) and _trace('trace', '')
               and _trace('events/sched/sched_switch/enable', '1'))
    for b in burners:
        b.start()
    until, out = time.monotonic() + args.seconds, {}
    threads = [threading.Thread(target=probe, args=(c, until, out)) for c in cpus]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for b in burners:
        b.join()
    preempted = None
    if tracing:
        _trace('events/sched/sched_switch/enable', '0')
        with open(f'{TRACING}/trace') as f:
            preempted = sum('==>' in line for line in f)
        _trace('events/sched/sched_switch/filter', '0')
    print(f'{args.seconds:g} s, {args.burn} busy loops, CPUs {cpus}')
    for cpu in cpus:
        gaps = sorted(out[cpu], key=lambda g: -g[1])
        worst = ', '.join(f'{g:.0f} ms (steal {s})' for _t, g, s in gaps[:5])
        print(f'  cpu{cpu}: {len(gaps)} gaps > 5 ms, {sum(g > 20 for _t, g, _s in gaps)} > 20 ms;'
              f' longest: {worst or "-"}')
    print('  SCHED_FIFO threads preempted by normal ones: '
          + ('no tracing here' if preempted is None else str(preempted)))
    if args.empty_loop > 0:
        from bench_floor import deadline_loop_child
        from bench_floor import in_child
        out = in_child(deadline_loop_child, args.empty_loop)
        stats = out['stats']
        print(f'empty 1 kHz deadline loop, {args.empty_loop:g} s ({out["scheduling"]}): '
              f'{100 * stats["on_time_fraction"]:.2f} % of cycles on time, '
              f'{stats["skipped"]} skipped, late p99 {stats["late_p99_ms"]:.2f} ms, '
              f'longest period {stats["period_max_ms"]:.1f} ms')


if __name__ == '__main__':
    main()
