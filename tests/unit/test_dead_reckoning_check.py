"""The reference-free attitude check of a replay (logs.replay_real.dead_reckoned_mps): the
logged specific force rotated by an attitude and integrated, on a synthetic hover whose
answer is known."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from logs.importing import ImportWriter, imu_payload
from logs.reader import read_log
from logs.replay_real import TOPICS, dead_reckoned_mps

G_MPS2 = 9.81
SECONDS = 20.0


def test_an_attitude_two_degrees_off_dead_reckons_to_g_sin_two_degrees_per_second(tmp_path):
    t_us = np.arange(0, round(SECONDS * 1e6) + 1, 5000, dtype=np.int64)  # 200 Hz
    out = tmp_path / "hover.mcap"
    writer = ImportWriter(out, source=tmp_path / "none", kind="synthetic")
    for t in t_us:  # level and still: the specific force is straight up, -g in FRD z
        writer.write("sensors/imu", int(t), imu_payload((0.0, 0.0, 0.0), (0.0, 0.0, -G_MPS2)))
    writer.commit()
    log = read_log(out, topics=TOPICS)
    level = np.tile([1.0, 0.0, 0.0, 0.0], (len(t_us), 1))
    pitched = np.tile(Rotation.from_euler("y", 2.0, degrees=True).as_quat()[[3, 0, 1, 2]],
                      (len(t_us), 1))  # fmt: skip
    assert dead_reckoned_mps(log, t_us, level, t_us) == pytest.approx(0.0, abs=1e-9)
    expected = G_MPS2 * math.sin(math.radians(2.0)) * SECONDS  # 6.85 m/s
    assert dead_reckoned_mps(log, t_us, pitched, t_us) == pytest.approx(expected, rel=1e-3)
    assert dead_reckoned_mps(log, t_us, pitched, t_us[:1]) is None  # nothing compared
    broken = pitched.copy()
    broken[len(t_us) // 2] = np.nan  # an estimate that went non-finite
    assert dead_reckoned_mps(log, t_us, broken, t_us) is None
