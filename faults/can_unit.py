"""The CAN fault insertion unit: between the drive master and the drives of a bus, on the
frames as the wire carries them, as a hardware fault insertion unit sits in the harness.

Every frame a side sends on a bus goes through :meth:`FaultInsertionUnit.pass_frames`,
which returns what the other side receives now; frames a delay holds come out of a later
call (:meth:`FaultInsertionUnit.due`). Per fault the unit keeps its own generator, seeded
from the run seed and the fault's place in the mission's list, and draws only for frames
inside the fault's window, in the order they are sent: in lockstep a run with faults
replays bit for bit. Time is the frames' sim time (their stamp), never the wall clock.

What each CAN type does (the catalogue: ``faults.catalogue``):

* ``frame_loss``: a frame lost with probability p (then ``burst - 1`` more in a row);
* ``delay``: every frame held ``delay_ms``;
* ``duplicate``: a frame delivered twice with probability p;
* ``corrupt``: with probability p the receiver's CRC check fails: it receives an error
  frame (``is_error_frame``) in its place;
* ``stale_counter``: with probability p the previous frame of that id is sent again in
  place of the new one;
* ``bus_off``: nothing passes either way for the window and ``recovery_s`` after it;
* ``babbling``: a node floods id ``id``; it wins arbitration and each of the bus's own
  frames is lost with probability ``load``; the receivers see the babbler's frames;
* ``wrong_id``: frames to the master carry the master's own COMMAND_FD id.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Literal

import can
import numpy as np

from faults.spec import FaultSpec, seed_sequence

Direction = Literal["to_drives", "to_master"]
#: The id a misconfigured node's frames carry (COMMAND_FD: the master's own frame).
WRONG_ID = 0x200


@dataclass
class _Active:
    spec: FaultSpec
    index: int
    rng: np.random.Generator
    burst_left: int = 0
    last: dict[tuple[str, int], can.Message] = field(default_factory=dict)
    injected_at_s: float | None = None
    frames_hit: int = 0


class FaultInsertionUnit:
    """The CAN faults of a run's fault list (the others are ignored).

    specs: the run's faults, in the mission's order (the place seeds each fault's
    generator). run_seed: the run's seed. Event-triggered faults start when
    :meth:`start_event` is called with their event.
    """

    def __init__(self, specs: Sequence[FaultSpec], run_seed: int) -> None:
        self.faults = [_Active(s, i, np.random.default_rng(seed_sequence(run_seed, i)))
                       for i, s in enumerate(specs) if s.type.startswith("can.")]
        self._event_start: dict[str, float] = {}
        self._held: list[tuple[float, int, str, Direction, can.Message]] = []
        self._seq = 0

    @property
    def empty(self) -> bool:
        return not self.faults

    def start_event(self, event: str, t_s: float) -> None:
        self._event_start.setdefault(event, t_s)

    def _window(self, f: _Active, t_s: float, tail_s: float = 0.0) -> bool:
        s = f.spec
        t0 = s.at_s if s.at_s is not None else self._event_start.get(s.event or "")
        if t0 is None or t_s < t0 - 1e-12:
            return False
        return s.for_s is None or t_s < t0 + s.for_s + tail_s - 1e-12

    def _hit(self, f: _Active) -> bool:
        """One opportunity inside the window: does the fault act on it (p, default 1)?"""
        s = f.spec
        if s.rate_hz is not None:
            # a rate per second over frames at the bus's cyclic rate: p per frame
            return bool(f.rng.random() < min(1.0, s.rate_hz * 0.0025))
        p = 1.0 if s.p is None else s.p
        return p >= 1.0 or bool(f.rng.random() < p)

    def pass_frames(self, bus: str, direction: Direction, frames: Sequence[can.Message],
                    t_s: float) -> list[can.Message]:
        """The frames ``direction``'s receiver gets now of those sent at ``t_s`` [s]."""
        out = self.due(bus, direction, t_s)
        for m in frames:
            out += self._one(bus, direction, m, t_s)
        return out

    def due(self, bus: str, direction: Direction, t_s: float) -> list[can.Message]:
        """Held frames of ``bus`` and ``direction`` due by ``t_s``, in sending order."""
        if not self._held:
            return []
        ready = [h for h in self._held if h[2] == bus and h[3] == direction
                 and h[0] <= t_s + 1e-12]
        if ready:
            self._held = [h for h in self._held if not (h[2] == bus and h[3] == direction
                                                        and h[0] <= t_s + 1e-12)]
        return [h[4] for h in sorted(ready, key=lambda h: (h[0], h[1]))]

    def _one(self, bus: str, direction: Direction, m: can.Message,
             t_s: float) -> list[can.Message]:
        frames = [m]
        delay_s = 0.0
        for f in self.faults:
            s = f.spec
            if s.target != bus:
                continue
            kind = s.type[4:]
            want = dict(s.params).get("direction", "both")
            if want != "both" and want != direction:
                continue
            tail = float(s.param("recovery_s")) if kind == "bus_off" else 0.0
            if not self._window(f, t_s, tail):
                continue
            if f.injected_at_s is None:
                f.injected_at_s = t_s
            frames = self._apply(f, kind, bus, direction, frames, t_s)
            if kind == "delay":
                delay_s = max(delay_s, float(s.param("delay_ms")) * 1e-3)
            if not frames:
                break
        if delay_s > 0.0 and frames:
            for fr in frames:
                self._seq += 1
                self._held.append((t_s + delay_s, self._seq, bus, direction, fr))
            return []
        return frames

    def _apply(self, f: _Active, kind: str, bus: str, direction: Direction,
               frames: list[can.Message], t_s: float) -> list[can.Message]:
        out: list[can.Message] = []
        for m in frames:
            key = (direction, m.arbitration_id)
            if kind == "frame_loss":
                if f.burst_left > 0:
                    f.burst_left -= 1
                    f.frames_hit += 1
                    continue
                if self._hit(f):
                    f.burst_left = int(f.spec.param("burst")) - 1
                    f.frames_hit += 1
                    continue
                out.append(m)
            elif kind == "duplicate":
                out.append(m)
                if self._hit(f):
                    f.frames_hit += 1
                    out.append(m)
            elif kind == "corrupt":
                if self._hit(f):
                    f.frames_hit += 1
                    out.append(can.Message(timestamp=m.timestamp, arbitration_id=m.arbitration_id,
                                           is_error_frame=True, is_extended_id=False,
                                           channel=m.channel))
                else:
                    out.append(m)
            elif kind == "stale_counter":
                prev = f.last.get(key)
                f.last[key] = m
                if prev is not None and self._hit(f):
                    f.frames_hit += 1
                    out.append(prev)
                else:
                    out.append(m)
            elif kind == "bus_off":
                f.frames_hit += 1
            elif kind == "babbling":
                load = float(f.spec.param("load"))
                flood = can.Message(timestamp=t_s, arbitration_id=int(f.spec.param("id")),
                                    data=bytes(8), is_extended_id=False, channel=m.channel)
                out.append(flood)
                if load >= 1.0 or f.rng.random() < load:
                    f.frames_hit += 1
                else:
                    out.append(m)
            elif kind == "wrong_id":
                if direction == "to_master":
                    f.frames_hit += 1
                    out.append(can.Message(timestamp=m.timestamp, arbitration_id=WRONG_ID,
                                           data=m.data, is_fd=m.is_fd, is_extended_id=False,
                                           bitrate_switch=m.bitrate_switch, channel=m.channel))
                else:
                    out.append(m)
            else:  # delay: timing only
                out.append(m)
        return out

    def injections(self) -> dict[int, float]:
        """The fault list's index -> sim time [s] each CAN fault first acted on a frame."""
        return {f.index: f.injected_at_s for f in self.faults if f.injected_at_s is not None}
