"""Restarting the reference model from the measured pose, after a long safe period.

A leg held by the safe torque for a while (an e-stop, a restarted controller, a following-error
fault) has sagged away from the reference model. Resuming the PID against the model would
pull the leg back at full gain; instead the model restarts where the leg is and rejoins the
reference smoothly (docs/safety.md). ModelRestart is the joint controller's side of that
handshake, Rejoin the model node's.
"""
import numpy as np

from exo_rmrctc.core.discrete import extrapolate

__all__ = ['ModelRestart', 'Rejoin', 'RESTART_TOLERANCE', 'RESTART_REPEAT_S']

# rad: leaving a long safe period with the leg this far from the model on some joint, the
# model restarts from the leg's pose (closer, the model is where the leg is already)
RESTART_TOLERANCE = np.radians(1.0)
# s: a restart request not answered this long after it was sent is sent again, from the pose
# the leg has then. A request published before the model's reader has matched a just-started
# controller's writer is lost (the topic is volatile), or repaired late.
RESTART_REPEAT_S = 0.2


class ModelRestart:
    """The joint controller's side: whether a state must wait for a restarted model.

    restart_after_s : a safe period at least this long, left with the leg more than
        RESTART_TOLERANCE from the model, asks the model to restart from the measured pose
        (0: never); lower, upper : the ranges of motion (rad), to which the model clips it.

    hold() is True while a restart is due or under way: the safe torque holds until the
    restarted model's tick arrives, stamped at or after the request and within
    RESTART_TOLERANCE of the requested pose as the model takes it (clipped to the ranges of
    motion; a sagged leg can rest on its end stop, beyond them). Ticks of the model that has
    not restarted yet (the request is late) do not count. A request that no such tick answers
    within RESTART_REPEAT_S is sent again from the leg's pose then. take() hands each request
    out once, for /exo/model_restart. A restart that ask() started for a return to track
    keeps_mode: the operating mode that held the leg goes on holding it meanwhile, instead
    of the safe torque.
    """

    def __init__(self, restart_after_s, lower, upper):
        self.after = float(restart_after_s)
        self.lower, self.upper = lower, upper
        self.repeat_ns = int(round(RESTART_REPEAT_S * 1e9))
        self.asked_ns = None         # a restart was asked for at this state stamp
        self.pose = None             # rad: the pose the model restarts from (clipped)
        self._request = None         # (stamp_ns, q, qd, repeat), until taken
        self.keeps_mode = False      # the restart under way is a return to track's
        self.restarts = 0
        self.requests = 0            # restarts plus the requests sent again

    @property
    def under_way(self):
        return self.asked_ns is not None

    def hold(self, stamp_ns, q, qd, sample, supervisor, estop_engaged):
        """Whether the state at stamp_ns (q, qd) must wait for a restarted model; sample: the
        model tick its command would use; supervisor: the controller's supervisor.Supervisor."""
        t = stamp_ns * 1e-9
        if self.asked_ns is None:
            if (supervisor.mode == 'running' or estop_engaged or not self.after
                    or t - supervisor.safe_since < self.after):
                return False
            model_q = extrapolate(sample.q, sample.qd, sample.qdd, t - sample.t)[0]
            if np.abs(model_q - q).max() <= RESTART_TOLERANCE:
                return False
            self.restarts += 1
            self.keeps_mode = False
            self._ask(stamp_ns, q, qd, repeat=False)
        if (sample.t < self.asked_ns * 1e-9
                or np.abs(sample.q - self.pose).max() > RESTART_TOLERANCE):
            # not the restarted model yet
            if stamp_ns - self.asked_ns >= self.repeat_ns:
                self._ask(stamp_ns, q, qd, repeat=True)
            return True
        self.asked_ns = self.pose = None
        self.keeps_mode = False
        return False

    def ask(self, stamp_ns, q, qd, sample, keeps_mode):
        """Restart the model from the measured pose now, if the leg is away from it: control
        returns to tracking after another operating mode held the leg (keeps_mode: that mode
        holds it until the restarted model's tick), or the states stopped for longer than
        their timeout (the safe torque holds it). Whether a restart is under way."""
        if self.asked_ns is not None:
            return True
        if sample is None:
            return False
        model_q = extrapolate(sample.q, sample.qd, sample.qdd, stamp_ns * 1e-9 - sample.t)[0]
        if np.abs(model_q - q).max() <= RESTART_TOLERANCE:
            return False
        self.restarts += 1
        self.keeps_mode = keeps_mode
        self._ask(stamp_ns, q, qd, repeat=False)
        return True

    def _ask(self, stamp_ns, q, qd, repeat):
        self.asked_ns = stamp_ns
        self.pose = np.clip(q, self.lower, self.upper)
        self._request = (stamp_ns, q.copy(), qd.copy(), repeat)
        self.requests += 1

    def take(self):
        """The request to publish, once: (stamp_ns, q, qd, repeat), or None; repeat tells a
        request sent again from a new restart."""
        request, self._request = self._request, None
        return request


class Rejoin:
    """The model node's side: after a restart at tick_ns from pose, the reference as the model
    follows it, from the pose to the reference along s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5
    over rejoin_s, so the leg is led back instead of pulled."""

    def __init__(self, tick_ns, pose, rejoin_ns):
        self.start_ns, self.pose, self.rejoin_ns = tick_ns, pose, rejoin_ns

    def done(self, tick_ns):
        return tick_ns - self.start_ns >= self.rejoin_ns

    def target(self, tick_ns, q_r, qd_r, qdd_r):
        tau = (tick_ns - self.start_ns) / self.rejoin_ns
        T = self.rejoin_ns * 1e-9
        s = tau ** 3 * (10 + tau * (-15 + 6 * tau))
        s1 = 30 * tau ** 2 * (1 - tau) ** 2 / T
        s2 = 60 * tau * (1 - tau) * (1 - 2 * tau) / T ** 2
        d = q_r - self.pose
        return self.pose + s * d, s1 * d + s * qd_r, s2 * d + 2 * s1 * qd_r + s * qdd_r
