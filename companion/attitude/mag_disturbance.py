"""Magnetic disturbance detection: when to trust the magnetometer for heading.

After VQF (Laidig and Seel, "VQF: Highly accurate IMU orientation estimation with bias
estimation and magnetic disturbance rejection", Information Fusion 91, 2023, section
3.3), in our own form: the field's strength |m| and its dip angle (between the field and
the horizontal, from the estimated down axis) are compared with a reference learnt from
undisturbed samples only. A sample whose strength differs by more than ``norm_gate``
(a fraction) or whose dip differs by more than ``dip_gate_rad`` is disturbed (a magnet,
a motor, steel nearby); the heading is then held on the gyro. Trust returns only after
``min_undisturbed_s`` of undisturbed samples, so a field passing through the gates on its
way back is not used.

The reference never learns from a disturbed sample (a running mean over every sample,
the previous design, was dragged along by a long disturbance until it accepted it and
kept the heading offset afterwards). A field that has really changed (another place,
a new mounting) is taken as the new reference once it has stayed steady, within the
gates of itself, for ``new_s`` while the vehicle turned faster than ``new_min_gyro_rad_s``
(a turn shows that the field moves with the body, not with a magnet beside it).
"""

from __future__ import annotations

import math


class MagDisturbance:
    def __init__(
        self,
        *,
        norm_gate: float,
        dip_gate_rad: float,
        ref_tau_s: float,
        min_undisturbed_s: float,
        new_s: float,
        new_min_gyro_rad_s: float,
    ) -> None:
        self.norm_gate = norm_gate
        self.dip_gate_rad = dip_gate_rad
        self.ref_tau_s = ref_tau_s
        self.min_undisturbed_s = min_undisturbed_s
        self.new_s = new_s
        self.new_min_gyro_rad_s = new_min_gyro_rad_s
        self.ref: list | None = None  # strength, dip (rad; None until the tilt is known)
        self.candidate: list[float] | None = None
        self.candidate_s = 0.0
        self.undisturbed_s = 0.0
        self.disturbed = False
        self.episodes = 0  # disturbances seen (for logs and tests)

    def _within(self, ref: list[float], norm: float, dip: float | None) -> bool:
        if abs(norm / ref[0] - 1.0) > self.norm_gate:
            return False
        return dip is None or ref[1] is None or abs(dip - ref[1]) <= self.dip_gate_rad

    @staticmethod
    def _follow(ref: list, norm: float, dip: float | None, alpha: float) -> None:
        ref[0] += alpha * (norm - ref[0])
        if dip is not None:
            ref[1] = dip if ref[1] is None else ref[1] + alpha * (dip - ref[1])

    def update(
        self, mag, down_body, gyro_norm_rad_s: float, dt_s: float, *, tilt_known: bool = True
    ) -> bool:
        """One magnetometer sample (any unit) with the estimated down axis in the body;
        True if the sample may correct the heading. Until ``tilt_known`` the dip cannot
        be measured: only the strength is tested (and learnt)."""
        norm = math.sqrt(mag[0] * mag[0] + mag[1] * mag[1] + mag[2] * mag[2])
        dip = None
        if tilt_known:
            s = (mag[0] * down_body[0] + mag[1] * down_body[1] + mag[2] * down_body[2]) / norm
            dip = math.asin(max(-1.0, min(1.0, s)))
        ref = self.ref
        if ref is None:  # the first field is the reference until shown otherwise
            self.ref = [norm, dip]
            self.undisturbed_s = self.min_undisturbed_s
            return True
        if self._within(ref, norm, dip):
            self.undisturbed_s += dt_s
            self.candidate, self.candidate_s = None, 0.0
            if self.undisturbed_s < self.min_undisturbed_s:
                return False
            self.disturbed = False
            self._follow(ref, norm, dip, min(1.0, dt_s / self.ref_tau_s))
            return True
        if not self.disturbed:
            self.episodes += 1
        self.disturbed = True
        self.undisturbed_s = 0.0
        cand = self.candidate
        if cand is None or not self._within(cand, norm, dip):
            self.candidate, self.candidate_s = [norm, dip], 0.0
            return False
        self._follow(cand, norm, dip, min(1.0, dt_s / self.ref_tau_s))
        if gyro_norm_rad_s >= self.new_min_gyro_rad_s:
            self.candidate_s += dt_s
        if self.candidate_s >= self.new_s:  # a new, steady field: the new reference
            self.ref, self.candidate, self.candidate_s = cand, None, 0.0
            self.disturbed = False
            self.undisturbed_s = self.min_undisturbed_s
            return True
        return False
