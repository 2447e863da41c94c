"""`view`: a bag, or an offline run's folder, to Foxglove or Lichtblick (docs/viewing.md)."""
import argparse
import pathlib

from exo_rmrctc.cli.args import add_command
from exo_rmrctc.cli.args import mcap_file
from exo_rmrctc.cli.args import new_file
from exo_rmrctc.cli.args import number
from exo_rmrctc.cli.args import PORT
from exo_rmrctc.cli.common import add_partial_arg
from exo_rmrctc.cli.common import opened_bag


def _bag_of(text):
    """The bag of a BAG or RUN_DIR argument: the file itself, or a run folder's run.mcap."""
    path = pathlib.Path(text)
    if path.is_dir():
        path = path / 'run.mcap'
        if not path.is_file():
            raise ValueError(f'RUN_DIR must hold the run.mcap of an offline run or a graph run '
                             f'(RUN_DIR: {text})')
    return str(path)


def cmd_view(args):
    from exo_rmrctc.io.live import bag_messages
    from exo_rmrctc.io.live import LiveSink
    from exo_rmrctc.io.live import play
    bag = _bag_of(args.bag)
    try:
        mcap_file('BAG')(bag)
    except argparse.ArgumentTypeError as exc:
        raise ValueError(str(exc)) from None
    code, _damage = opened_bag(bag, args.partial)
    if args.still:
        from exo_rmrctc.analysis.still import still
        print(f'wrote {still(bag, args.still, args.at)}')
        return code
    types, messages = bag_messages(bag)
    sink = LiveSink(host=args.host, port=args.port, rate_hz=args.throttle_hz,
                    name=f'exo_rmrctc view {pathlib.Path(bag).name}', playback=True)
    for topic, type_name in types.items():
        sink.add_topic(topic, type_name)
    span = (messages[-1][0] - messages[0][0]) * 1e-9
    print(f'serving {len(messages)} messages on {len(types)} topics of {bag} ({span:.1f} s '
          f'at {args.rate:g}x{", looped" if args.loop else ""}) on '
          f'ws://{args.host}:{sink.port}; open it in Foxglove or Lichtblick '
          '(docs/viewing.md), Ctrl-C to stop', flush=True)
    served = 0
    try:
        served = play(sink, messages, rate=args.rate, loop=args.loop)
    except KeyboardInterrupt:
        pass
    finally:
        sink.close()
    print(f'served {served} messages')
    return code


def add_parsers(sub):
    p = add_command(
        sub, 'view', 'serve a bag (BAG) or an offline run (RUN_DIR) to Foxglove or Lichtblick '
        'with its recorded times',
        ['exo-rmrctc view out/r1.mcap', 'exo-rmrctc view out/seq --rate 2 --loop',
         'exo-rmrctc view out/r1.mcap --still out/r1.png --at 10'],
        description='A bag, or the folder an offline run wrote, served on a Foxglove WebSocket '
        '(ws://127.0.0.1:8765 unless --port; subprotocols foxglove.sdk.v1 and '
        'foxglove.websocket.v1) at its recorded pace, until Ctrl-C: open it in '
        'Foxglove or Lichtblick and load config/foxglove_layout.json (docs/viewing.md). '
        '--still draws that layout on the bag into a PNG instead.')
    p.add_argument('bag', metavar='BAG|RUN_DIR',
                   help='an MCAP bag, or a folder holding the run.mcap of a run')
    p.add_argument('--port', type=PORT, default=8765, help='WebSocket port (default 8765)')
    p.add_argument('--host', default='127.0.0.1',
                   help='address to bind (default 127.0.0.1, this host only)')
    p.add_argument('--rate', type=number('--rate', float, 0.0, 100.0, lo_open=True),
                   default=1.0, help='playback speed factor (default 1)')
    p.add_argument('--loop', action='store_true', help='start again at the end')
    p.add_argument('--throttle-hz', type=number('--throttle-hz', float, 0.0, 1e4, unit='Hz'),
                   default=0.0, help='at most this many messages per s on each topic '
                   '(default 0: every message)')
    p.add_argument('--still', type=new_file('--still'), metavar='PNG',
                   help='instead of serving, draw the layout on the bag into PNG')
    p.add_argument('--at', type=number('--at', float, 0.0, 1e6, unit='s'),
                   help='--still: the moment the leg is drawn at (default: the middle)')
    add_partial_arg(p)
    p.set_defaults(func=cmd_view)
