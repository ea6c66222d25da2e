"""A reference gate: translation and orientation of any source engaged and released at run time.

Released, the gated part holds where it was (zero velocity); engaged again, it follows the source relative to
where it was re-engaged (as a clutch: the operator's motion while released is not replayed). Position offset
``p = p_src + Δp``; rotation offset applied in the base frame, ``R = R_Δ·R_src`` (``ω = R_Δ·ω_src``). The step
each change makes in the reference twist is smoothed by the session's ``taskctl.transition.ReferenceBlend``.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from taskctl.reference import Reference


class PoseGate:
    """Engage/release the translation and the orientation of a reference stream (base frame)."""

    def __init__(self) -> None:
        self.translation = True
        self.orientation = True
        self._offset_p = np.zeros(3)
        self._offset_R = np.eye(3)
        self._last_source: Reference | None = None
        self._last: Reference | None = None

    def reset(self) -> None:
        """Both engaged, no offsets, no history (a new source)."""
        self.__init__()

    def set(self, part: str, engaged: bool) -> bool:
        """Engage or release ``part`` ("translation" or "orientation"); True when that changed its state.
        Re-engaging needs a reference seen before (else the offsets stay as they are)."""
        if part not in ("translation", "orientation"):
            raise ValueError(f"unknown part {part!r}; use 'translation' or 'orientation'")
        if getattr(self, part) == engaged:
            return False
        source, last = self._last_source, self._last
        if engaged and source is not None and last is not None:
            if part == "translation":
                self._offset_p = last.pose.translation - source.pose.translation
            else:
                self._offset_R = last.pose.rotation @ source.pose.rotation.T
        setattr(self, part, engaged)
        return True

    def apply(self, ref: Reference) -> Reference:
        """The gated reference for the source's ``ref``."""
        held = self._last
        p = ref.pose.translation + self._offset_p
        R = self._offset_R @ ref.pose.rotation
        twist = np.concatenate([ref.twist[:3], self._offset_R @ ref.twist[3:]])
        accel = np.concatenate([ref.accel[:3], self._offset_R @ ref.accel[3:]])
        if held is not None and not self.translation:
            p, twist[:3], accel[:3] = held.pose.translation, 0.0, 0.0
        if held is not None and not self.orientation:
            R, twist[3:], accel[3:] = held.pose.rotation, 0.0, 0.0
        self._last_source = ref
        self._last = Reference(ref.t, pin.SE3(R, p), twist, accel)
        return self._last
