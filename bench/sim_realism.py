"""The simulator's `real` profile against a real PX4 hover: spectra, lines, noise, GPS.

Reads ``quadrotor_local.ulg`` (pyulog): ``sensor_combined`` (resampled onto a uniform grid
at its median rate, 222.4 Hz), ``actuator_motors``. Finds its rest (motors stopped), idle
(armed, on the ground) and hover windows, the hover throttle, the rotor lines of the
accelerometer and gyro spectra (Welch), and flies the simulator in process at the same
IMU rate: a hover at 2 m flown by the companion's pipeline (the rotor speeds the vehicle
flies, as its controller moves them), an open-loop hover for the GPS, a rest with the motors
stopped, the start-up idle and a free fall for the GPS delay; the motors' field on the
log's compasses (``sensor_mag``, ``battery_status``) against the drawn vehicles'. Prints
a table, writes JSON (``--json``) and a figure of both spectra (``--png``). ``--fit``
prints the figures of the real profile's vibration model fitted to the log
(sim/sensors.py REAL_IMU).

    python bench/sim_realism.py [--log FILE] [--seconds 60] [--seed 0] [--json FILE]
                                [--png FILE] [--fit] [--compass-seeds 12]

Exit 0 (targets met or not: the table says), 2 when the log cannot be read.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np
from scipy import integrate, signal

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from sim.params import VehicleParams  # noqa: E402
from sim.sensors import IMU_PROFILES  # noqa: E402
from sim.vehicle import Vehicle, VehicleConfig  # noqa: E402

DEFAULT_LOG = REPO.parent / "shared" / "data" / "real" / "px4" / "quadrotor_local.ulg"
BAND_HZ = (10.0, 100.0)
LINE_HALF_WIDTH_HZ = 6.0
NPERSEG = 1024


def sinc(x: float) -> float:
    return 1.0 if x == 0 else math.sin(math.pi * x) / (math.pi * x)


def alias_hz(f_hz: float, fs_hz: float) -> float:
    """Where a line at f appears after sampling at fs (folded into 0..fs/2)."""
    f = f_hz % fs_hz
    return fs_hz - f if f > fs_hz / 2 else f


# -- the real log -------------------------------------------------------------------------
def load_log(path: Path) -> dict:
    from pyulog import ULog

    names = ["sensor_combined", "actuator_motors", "actuator_outputs"]
    ulog = ULog(str(path), message_name_filter_list=names)
    d = {x.name: x.data for x in ulog.data_list if x.multi_id == 0}
    sc, am, ao = d["sensor_combined"], d["actuator_motors"], d["actuator_outputs"]
    t = (sc["timestamp"] - ulog.start_timestamp) / 1e6
    fs = 1.0 / float(np.median(np.diff(t)))
    grid = np.arange(t[0], t[-1], 1.0 / fs)
    gyro = np.array([np.interp(grid, t, sc[f"gyro_rad[{k}]"]) for k in range(3)]).T
    accel = np.array([np.interp(grid, t, sc[f"accelerometer_m_s2[{k}]"]) for k in range(3)]).T
    tm = (am["timestamp"] - ulog.start_timestamp) / 1e6
    motors = np.array([am[f"control[{k}]"] for k in range(4)]).T
    to = (ao["timestamp"] - ulog.start_timestamp) / 1e6
    return {"t": grid, "fs": fs, "gyro": gyro, "accel": accel, "tm": tm, "motors": motors,
            "to": to, "pwm": np.array([ao[f"output[{k}]"] for k in range(4)]).T}  # fmt: skip


def log_windows(log: dict) -> dict[str, tuple[float, float]]:
    """idle: armed (the log starts at arming), outputs at their minimum (1100 us), no
    throttle yet: the log's only quiet stretch, it has no disarmed rest; hover: mean
    throttle above 0.55, from 5 s after it is first reached to 2 s before the last time."""
    tm, mean = log["tm"], log["motors"].mean(axis=1)
    armed = log["to"][np.argmax(log["pwm"].min(axis=1) >= 1090)]
    throttle = tm[np.argmax(np.nan_to_num(mean) > 0.005)]
    high = tm[mean > 0.55]
    return {"idle": (float(armed + 0.1), float(throttle)),
            "hover": (float(high[0] + 5.0), float(high[-1] - 2.0))}  # fmt: skip


def cut(log: dict, key: str, window: tuple[float, float]) -> np.ndarray:
    m = (log["t"] >= window[0]) & (log["t"] < window[1])
    return log[key][m]


def psd(x: np.ndarray, fs: float) -> tuple[np.ndarray, np.ndarray]:
    return signal.welch(x, fs=fs, nperseg=NPERSEG, axis=0)


def find_fundamentals(f: np.ndarray, p_sum: np.ndarray) -> list[float]:
    """The two strongest lines of the summed accelerometer PSD in 40-80 Hz, at least 10 Hz
    apart, each as the power-weighted centroid within LINE_HALF_WIDTH_HZ of its peak."""
    smooth = np.convolve(p_sum, np.ones(9) / 9, mode="same")
    band = (f >= 40) & (f <= 80)
    idx = np.where(band)[0]
    first = idx[np.argmax(smooth[idx])]
    rest = idx[np.abs(f[idx] - f[first]) > 10]
    second = rest[np.argmax(smooth[rest])]
    out = []
    for i in sorted((first, second)):
        m = np.abs(f - f[i]) <= LINE_HALF_WIDTH_HZ
        out.append(float(np.sum(f[m] * smooth[m]) / np.sum(smooth[m])))
    return out


def line_power(f, p, centre_hz, floor):
    """Power of a line above the floor (per axis), over +-LINE_HALF_WIDTH_HZ."""
    m = np.abs(f - centre_hz) <= LINE_HALF_WIDTH_HZ
    df = f[1] - f[0]
    return np.clip(p[m] - floor, 0.0, None).sum(axis=0) * df


def band_floor(f, p, exclude_hz):
    m = (f >= BAND_HZ[0]) & (f <= BAND_HZ[1])
    for c in exclude_hz:
        m &= np.abs(f - c) > LINE_HALF_WIDTH_HZ
    return np.median(p[m], axis=0)


def analyse_real(log: dict) -> dict:
    fs, w = log["fs"], log_windows(log)
    acc, gyr = cut(log, "accel", w["hover"]), cut(log, "gyro", w["hover"])
    f, pa = psd(acc, fs)
    _, pg = psd(gyr, fs)
    fund = find_fundamentals(f, pa.sum(axis=1))
    harm = [alias_hz(2 * x, fs) for x in fund]
    lines = fund + harm
    tm = log["tm"]
    hov = (tm >= w["hover"][0]) & (tm < w["hover"][1])
    motors = log["motors"][hov].mean(axis=0)
    out = {"fs_hz": fs, "windows_s": w, "f": f, "psd_accel": pa, "psd_gyro": pg,
           "fundamentals_hz": fund, "harmonics_aliased_hz": harm,
           "hover_throttle": float(motors.mean()), "motor_throttle": motors.tolist()}  # fmt: skip
    for name, p in (("accel", pa), ("gyro", pg)):
        floor = band_floor(f, p, lines)
        out[f"{name}_floor"] = floor
        out[f"{name}_line_power"] = [sum(line_power(f, p, c, floor) for c in pair)
                                     for pair in (fund, harm)]  # fmt: skip
    for key in ("idle",):
        out[f"{key}_gyro_std"] = cut(log, "gyro", w[key]).std(axis=0)
        out[f"{key}_accel_std"] = cut(log, "accel", w[key]).std(axis=0)
        out[f"{key}_gyro_mean"] = cut(log, "gyro", w[key]).mean(axis=0)
    # throttle -> frequency: the low-throttle motor pair (2, 3) with the lower line
    pairs = sorted([motors[:2].mean(), motors[2:].mean()])
    out["pair_throttle"] = pairs
    out["hz_per_throttle"] = [fund[0] / pairs[0], fund[1] / pairs[1]]
    return out


def fit_profile(real: dict, fs: float, w_hover_rad_s: float) -> dict:
    """Amplitudes of the real profile's lines (V1) and broadband (V2), such that our
    vehicle at its hover, sampled at the log's rate, has the log's line power per
    harmonic and axis and its broadband floor."""
    f_rotor = w_hover_rad_s / (2 * math.pi)
    fit = {}
    for name in ("accel", "gyro"):
        amps = []
        for h, power in enumerate(real[f"{name}_line_power"], start=1):
            # four rotors add as four times one rotor's power (sim/realism.py LINE_PHASES);
            # one line of amplitude A sampled with averaging has power (A sinc)^2 / 2
            att = abs(sinc(h * f_rotor / fs))
            amps.append(tuple(float(math.sqrt(2 * p / 4) / att) for p in power))
        fit[f"{name}_line"] = amps
        rest_std = real[f"idle_{name}_std"]
        white = 2 * rest_std**2 / fs  # one-sided PSD of the white sensor noise
        extra = np.clip(real[f"{name}_floor"] - white, 0.0, None)
        fit[f"{name}_broadband"] = tuple(float(v) for v in np.sqrt(extra * fs / 2))
    return fit


def _mag_calibrated(params: dict, mag) -> tuple[np.ndarray, int]:
    """sensor_mag (raw, body axes for CAL_MAGn_ROT 0 or -1 as in this log) through the
    log's own CAL_MAGn offsets, scales and off-diagonals; also its priority (0: unused)."""
    dev = int(mag["device_id"][0])
    n = next(i for i in range(4) if params.get(f"CAL_MAG{i}_ID") == dev)
    off = np.array([params[f"CAL_MAG{n}_{a}OFF"] for a in "XYZ"])
    s = np.diag([params[f"CAL_MAG{n}_{a}SCALE"] for a in "XYZ"])
    o = [params[f"CAL_MAG{n}_{a}ODIAG"] for a in "XYZ"]
    for (i, j), v in zip(((0, 1), (0, 2), (1, 2)), o, strict=True):
        s[i, j] = s[j, i] = v
    raw = np.array([mag["x"], mag["y"], mag["z"]]).T
    return (s @ (raw - off).T).T, int(params.get(f"CAL_MAG{n}_PRIO", 0))


def log_compass(path: Path, windows: dict) -> list[dict]:
    """(M1) the motors' field on each compass of the log: its tilt-compensated reading
    in the hover minus the idle (0.5 A against 19.6 A), in a frame that turns with the
    gyro's integrated yaw, so a turn of the vehicle is not taken for interference; the
    heading shift is the compass heading's change less the gyro's."""
    from pyulog import ULog
    from scipy.spatial.transform import Rotation

    names = ["sensor_mag", "battery_status", "vehicle_attitude", "sensor_combined"]
    ulog = ULog(str(path), message_name_filter_list=names)
    t0 = ulog.start_timestamp
    d = {(x.name, x.multi_id): x.data for x in ulog.data_list}
    bat, att, sc = d[("battery_status", 0)], d[("vehicle_attitude", 0)], d[("sensor_combined", 0)]
    ta = (att["timestamp"] - t0) / 1e6
    quat = np.array([att[f"q[{k}]"] for k in (1, 2, 3, 0)]).T  # scipy: x, y, z, w
    roll, pitch = Rotation.from_quat(quat).as_euler("ZYX")[:, :0:-1].T
    tg = (sc["timestamp"] - t0) / 1e6
    p, q, r = (sc[f"gyro_rad[{k}]"] for k in range(3))
    ph, th = np.interp(tg, ta, roll), np.interp(tg, ta, pitch)
    yaw_rate = (q * np.sin(ph) + r * np.cos(ph)) / np.cos(th)  # Euler-rate map (3.19)
    yaw_gyro = integrate.cumulative_trapezoid(yaw_rate, tg, initial=0.0)
    out = []
    for (name, inst), mag in sorted(d.items()):
        if name != "sensor_mag":
            continue
        m, prio = _mag_calibrated(ulog.initial_parameters, mag)
        tm = (mag["timestamp"] - t0) / 1e6
        f, t = np.interp(tm, ta, roll), np.interp(tm, ta, pitch)
        mx, my, mz = m.T
        xh = mx * np.cos(t) + (my * np.sin(f) + mz * np.cos(f)) * np.sin(t)
        yh = my * np.cos(f) - mz * np.sin(f)
        down = -mx * np.sin(t) + (my * np.sin(f) + mz * np.cos(f)) * np.cos(t)
        # horizontal field in a frame fixed to the ground (turned back by the gyro's yaw)
        level = (xh + 1j * yh) * np.exp(1j * np.interp(tm, tg, yaw_gyro))
        amps = np.interp(tm, (bat["timestamp"] - t0) / 1e6, bat["current_a"])
        sel = {k: (tm >= a) & (tm < b) for k, (a, b) in windows.items()}
        dh = level[sel["hover"]].mean() - level[sel["idle"]].mean()
        dv = down[sel["hover"]].mean() - down[sel["idle"]].mean()
        da = amps[sel["hover"]].mean() - amps[sel["idle"]].mean()
        shift = np.angle(level[sel["hover"]].mean() / level[sel["idle"]].mean(), deg=True)
        out.append({"instance": inst, "used": prio > 0, "delta_current_a": float(da),
                    "field_gauss": float(math.hypot(abs(dh), dv)),
                    "horizontal_gauss": float(abs(dh)),
                    "mgauss_per_a": float(1000 * math.hypot(abs(dh), dv) / da),
                    "heading_shift_deg": float(-shift)})  # fmt: skip
    return out


def log_power(path: Path, windows: dict) -> dict:
    """The log's battery in its hover: cells (BAT1_N_CELLS), volts, amps, watts."""
    from pyulog import ULog

    ulog = ULog(str(path), message_name_filter_list=["battery_status"])
    b = ulog.data_list[0].data
    t = (b["timestamp"] - ulog.start_timestamp) / 1e6
    m = (t >= windows["hover"][0]) & (t < windows["hover"][1])
    volts, amps = float(b["voltage_v"][m].mean()), float(b["current_a"][m].mean())
    return {"cells": int(ulog.initial_parameters.get("BAT1_N_CELLS", 0)), "volts": volts,
            "amps": amps, "watts": volts * amps}  # fmt: skip


def sim_compass(fs: float, seeds: range, headings=(0.0, 90.0, 180.0, 270.0)) -> dict:
    """(M1) per drawn vehicle and heading: the compass heading (level, tilt compensation
    trivial) at hover less the same vehicle's with the motors stopped, as in the log."""

    def heading(seed, yaw_deg, air):
        v = Vehicle(VehicleConfig(seed=seed, sensor_profile="real", gps_profile="real",
                                  imu_hz=fs, initial_yaw_deg=yaw_deg, startup_idle=False,
                                  initial_altitude_m=50.0 if air else 0.0))  # fmt: skip
        pulse = [v.hover_pulse_ms] * 4 if air else None
        m = np.array([v.step(pulse).mag_gauss for _ in range(round(fs))]).mean(axis=0)
        m -= v.draw.hard_iron_gauss  # as the compass calibration before flight finds it
        return math.atan2(-m[1], m[0]), v.draw.mag_motor_gauss_per_a

    shifts, per_a = [], []
    for seed in seeds:
        for yaw in headings:
            h_air, k = heading(seed, yaw, True)
            h_rest, _ = heading(seed, yaw, False)
            shifts.append(math.degrees(abs((h_air - h_rest + math.pi) % (2 * math.pi) - math.pi)))
        per_a.append(1000 * float(np.linalg.norm(k)))
    return {"seeds": len(seeds), "abs_heading_shift_deg_p10_p50_p90":
            np.percentile(shifts, [10, 50, 90]).tolist(), "max_deg": max(shifts),
            "mgauss_per_a_range": (min(per_a), max(per_a))}  # fmt: skip


def propeller_check(par: VehicleParams, rho_kgpm3: float = 1.225) -> dict:
    """Is the hover rotor speed right for the mass? The propeller that k_T implies,
    T = C_T rho n^2 D^4 (n in rev/s), for the usual static thrust coefficients C_T of
    two-blade propellers, 0.08-0.13; its tip speed, disk loading and ideal (momentum
    theory) hover power, T^1.5 / sqrt(2 rho A) per rotor."""
    k_t, w_h = par.thrust_coeff_n_per_rad2s2, par.hover_pulse_ms * par.motor_gain_rad_s_per_ms
    thrust = par.mass_kg * 9.81 / 4
    out = {"hover_rotor_hz": w_h / (2 * math.pi), "thrust_per_rotor_n": thrust}
    for c_t in (0.08, 0.10, 0.13):
        d_m = (k_t * (2 * math.pi) ** 2 / (c_t * rho_kgpm3)) ** 0.25
        area = math.pi * d_m**2 / 4
        power_w = 4 * thrust**1.5 / math.sqrt(2 * rho_kgpm3 * area)
        out[f"ct_{c_t}"] = {"diameter_in": d_m / 0.0254, "tip_mps": w_h * d_m / 2,
                            "disk_loading_npm2": thrust / area,
                            "ideal_power_w": power_w}  # fmt: skip
    # the propeller that fits the frame: adjacent rotors 2 l sin(45 deg) apart
    out["max_diameter_in"] = 2 * par.arm_m * math.sin(math.pi / 4) / 0.0254
    # the report's yaw drag against its thrust: torque / thrust, metres (PX4's CA_ROTOR_KM)
    out["torque_per_thrust_m"] = par.yaw_drag_nm_per_rad2s2 / k_t
    return out


# -- the simulator ------------------------------------------------------------------------
def fly_hover(config: VehicleConfig, seconds: float) -> dict:
    """The companion's pipeline (its default estimator) flies the vehicle: take off to 2 m,
    as the log's hover, settle 5 s, hover `seconds`; the IMU, the rotor speeds the vehicle
    flies and the pulses. The compass offsets are the drawn hard iron, as a calibration
    before flight finds them."""
    from sitl.closed_loop import PipelineFlight

    flight = PipelineFlight(sim_config=config, profile="modern")
    v = flight.vehicle
    for axis, gauss in zip("XYZ", v.draw.hard_iron_gauss, strict=True):
        flight.autopilot.set_param(f"COMPASS_OFS_{axis}", gauss * 1000.0)  # mGauss
    flight.run(3.0)
    flight.take_off(2.0)
    flight.run(5.0)
    imu, rotors, pulses = [], [], []
    for _ in range(round(seconds * config.imu_hz)):
        pulses.append(flight.step())
        imu.append((*v.last_sample.accel_mps2, *v.last_sample.gyro_rad_s))
        rotors.append(v.truth.rotor_rad_s)
    imu = np.array(imu)
    return {"accel": imu[:, :3], "gyro": imu[:, 3:], "rotor_hz": np.array(rotors) / (2 * math.pi),
            "pulse_ms": np.array(pulses), "clips": dict(v.clip_counts)}  # fmt: skip


def run_sim(fs: float, seconds: float, seed: int) -> dict:
    base = dict(seed=seed, sensor_profile="real", gps_profile="real", imu_hz=fs)
    flown = fly_hover(VehicleConfig(**base), seconds)
    # the GPS figures from an open-loop hover at 100 m (truth still: the error is the fix's)
    hover = Vehicle(VehicleConfig(**base, initial_altitude_m=100.0))
    pulse = [hover.hover_pulse_ms] * 4
    s = [hover.step(pulse) for _ in range(round(min(seconds, 60.0) * fs))]
    gps_err = np.array([np.subtract(x.gps.vel_ned_mps, hover.truth.vel_ned_mps)
                        for x in s if x.gps is not None])  # fmt: skip
    eph = np.array([x.gps.eph_m for x in s if x.gps is not None])
    sacc = np.array([x.gps.speed_acc_mps for x in s if x.gps is not None])
    rest = Vehicle(VehicleConfig(**base, startup_idle=False))
    r = [rest.step(None) for _ in range(round(10 * fs))]
    idle = Vehicle(VehicleConfig(**base))
    i = [idle.step(None) for _ in range(round(10 * fs))]
    p = hover.params
    return {"gyro": flown["gyro"], "accel": flown["accel"],
            "rotor_hz": float(flown["rotor_hz"].mean()),
            "rotor_hz_std": flown["rotor_hz"].std(axis=0).tolist(),
            "throttle": float((flown["pulse_ms"].mean() - p.pulse_min_ms)
                              / (p.pulse_max_ms - p.pulse_min_ms)),
            "rest_gyro_std": np.array([x.gyro_rad_s for x in r]).std(axis=0),
            "rest_accel_std": np.array([x.accel_mps2 for x in r]).std(axis=0),
            "idle_gyro_std": np.array([x.gyro_rad_s for x in i]).std(axis=0),
            "idle_accel_std": np.array([x.accel_mps2 for x in i]).std(axis=0),
            "gps_vel_noise_mps": gps_err.std(axis=0), "eph_range_m": (eph.min(), eph.max()),
            "speed_acc_range_mps": (sacc.min(), sacc.max()),
            "gps_delay_s": measure_gps_delay(fs, seed), "gps_delay_drawn_s": hover.gps_delay_s,
            "clips": flown["clips"]}  # fmt: skip


def measure_gps_delay(fs: float, seed: int) -> float:
    """Free fall from 500 m: the lag that best lines up the fixes' vertical speed with the
    true vertical speed (an oracle independent of how the simulator keeps its history)."""
    v = Vehicle(VehicleConfig(seed=seed, sensor_profile="real", gps_profile="real", imu_hz=fs,
                              initial_altitude_m=500.0))  # fmt: skip
    truth, fixes = [], []
    for k in range(round(6 * fs)):
        s = v.step(None)
        truth.append(v.truth.vel_ned_mps[2])
        if s.gps is not None:
            fixes.append((k, s.gps.vel_ned_mps[2]))
    truth = np.array(truth)
    lags = np.arange(0, round(0.4 * fs))
    cost = [sum((vz - truth[k - lag]) ** 2 for k, vz in fixes if k - lag >= 0) for lag in lags]
    return float(lags[int(np.argmin(cost))] / fs)


def line_centre(f, p_sum, centre_hz) -> tuple[float, float]:
    """A line's power-weighted centre and width (standard deviation) above the band's
    median, within LINE_HALF_WIDTH_HZ of centre_hz."""
    m = np.abs(f - centre_hz) <= LINE_HALF_WIDTH_HZ
    w = np.clip(p_sum[m] - np.median(p_sum[(f >= BAND_HZ[0]) & (f <= BAND_HZ[1])]), 0.0, None)
    c = float(np.sum(f[m] * w) / np.sum(w))
    return c, float(math.sqrt(np.sum((f[m] - c) ** 2 * w) / np.sum(w)))


def sim_lines(f, p_sum, fs, rotor_hz) -> list[tuple[float, float]]:
    """Measured centres and widths of the simulator's lines near where the mean rotor
    speed it flew puts them (folded about fs / 2)."""
    return [line_centre(f, p_sum, alias_hz(h * rotor_hz, fs)) for h in (1, 2)]


def compare(real: dict, sim: dict, fs: float) -> dict:
    f = real["f"]
    band = (f >= BAND_HZ[0]) & (f <= BAND_HZ[1])
    df = f[1] - f[0]
    res = {}
    for name in ("accel", "gyro"):
        _, ps = psd(sim[name], fs)
        pr = real[f"psd_{name}"]
        res[f"psd_sim_{name}"] = ps
        res[f"{name}_band_power_real"] = (pr[band].sum(axis=0) * df).tolist()
        res[f"{name}_band_power_sim"] = (ps[band].sum(axis=0) * df).tolist()
        # bins within a factor 2, after smoothing both over 5 Hz (lines are 5-10 Hz wide)
        k = max(1, round(5.0 / df))
        box = np.ones(k) / k
        sm = [np.apply_along_axis(np.convolve, 0, q, box, "same") for q in (pr, ps)]
        ratio = sm[1][band] / sm[0][band]
        res[f"{name}_bins_within_2x"] = ((ratio >= 0.5) & (ratio <= 2.0)).mean(axis=0).tolist()
        res[f"{name}_median_ratio"] = np.median(ratio, axis=0).tolist()
    _, pa = psd(sim["accel"], fs)
    res["sim_lines_hz"], res["sim_line_width_hz"] = zip(
        *sim_lines(f, pa.sum(axis=1), fs, sim["rotor_hz"]), strict=True
    )
    res["real_line_width_hz"] = [line_centre(f, real["psd_accel"].sum(axis=1), c)[1]
                                 for c in real["fundamentals_hz"]]  # fmt: skip
    res["sim_lines_expected_hz"] = [alias_hz(h * sim["rotor_hz"], fs) for h in (1, 2)]
    return res


def table(real: dict, sim: dict, cmp: dict) -> list[dict]:
    rows = []

    def row(what, axis, r, s, target, met):
        rows.append({"what": what, "axis": axis, "real": r, "sim": s, "target": target,
                     "met": met})  # fmt: skip

    for name, unit in (("accel", "(m/s^2)^2"), ("gyro", "(rad/s)^2")):
        for k, ax in enumerate("xyz"):
            r, s = cmp[f"{name}_band_power_real"][k], cmp[f"{name}_band_power_sim"][k]
            row(f"{name} power 10-100 Hz {unit}", ax, r, s, "ratio 0.5-2", 0.5 <= s / r <= 2)
        for k, ax in enumerate("xyz"):
            frac = cmp[f"{name}_bins_within_2x"][k]
            row(f"{name} PSD bins within 2x (5 Hz smoothed)", ax, None, frac, "all", frac == 1)
    fund = sum(real["fundamentals_hz"]) / 2
    row(
        "rotor fundamental at hover, Hz (real: mean of its two pairs)",
        "-",
        fund,
        sim["rotor_hz"],
        "within 10 %",
        abs(sim["rotor_hz"] / fund - 1) <= 0.10,
    )
    row("hover throttle (0..1)", "-", real["hover_throttle"], sim["throttle"], "same", None)
    row("accel line width at hover, Hz (real: its two lines; sim: h=1)", "-",
        "{:.1f}, {:.1f}".format(*cmp["real_line_width_hz"]), cmp["sim_line_width_hz"][0],
        "-", None)  # fmt: skip
    for h, (m, e) in enumerate(
        zip(cmp["sim_lines_hz"], cmp["sim_lines_expected_hz"], strict=True), 1
    ):
        row(
            f"sim line h={h} vs its rotor speed (aliased), Hz",
            "-",
            e,
            m,
            "within 10 %",
            abs(m / e - 1) <= 0.10,
        )
    for key, what in (("rest", "sim motors stopped"), ("idle", "sim start-up idle")):
        for name, unit in (("gyro", "deg/s"), ("accel", "m/s^2")):
            sc = math.degrees(1) if name == "gyro" else 1.0
            for k, ax in enumerate("xyz"):
                r, s = real[f"idle_{name}_std"][k] * sc, sim[f"{key}_{name}_std"][k] * sc
                row(f"{name} std {unit}: log idle, {what}", ax, r, s, "ratio 0.5-2",
                    0.5 <= s / r <= 2)  # fmt: skip
    row(
        "GPS delay s (free fall)",
        "-",
        None,
        sim["gps_delay_s"],
        "0.10-0.20",
        0.10 <= sim["gps_delay_s"] <= 0.20,
    )
    for k, ax in enumerate("NED"):
        v = sim["gps_vel_noise_mps"][k]
        row("GPS velocity noise m/s", ax, None, v, "> 0.05", v > 0.05)
    row(
        "GPS eph min..max m",
        "-",
        None,
        "{:.2f}..{:.2f}".format(*sim["eph_range_m"]),
        "changes",
        sim["eph_range_m"][1] > 1.2 * sim["eph_range_m"][0],
    )
    used = next(c for c in real["compass"] if c["used"])
    mc = sim["compass"]
    lo, hi = (1000 * x for x in IMU_PROFILES["real"].real.mag_motor_gauss_per_a)
    row("compass field per amp, mG/A (log: the compass PX4 used; sim: drawn)", "-",
        used["mgauss_per_a"], f"{lo:.1f}..{hi:.1f}", "-", None)  # fmt: skip
    p10, p50, p90 = mc["abs_heading_shift_deg_p10_p50_p90"]
    shift = abs(used["heading_shift_deg"])
    row(f"compass heading shift at hover, deg (sim: p10..p90, median {p50:.1f})", "-", shift,
        f"{p10:.1f}..{p90:.1f}", "log inside", p10 <= shift <= p90)  # fmt: skip
    return rows


def fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, str):
        return v
    if isinstance(v, bool):
        return "yes" if v else "NO"
    return f"{v:.3g}"


def print_table(rows: list[dict]) -> None:
    print(f"{'quantity':58} {'ax':>2} {'real':>10} {'sim':>10} {'target':>12} met")
    for r in rows:
        met = "-" if r["met"] is None else ("yes" if r["met"] else "NO")
        print(f"{r['what']:58} {r['axis']:>2} {fmt(r['real']):>10} {fmt(r['sim']):>10} "
              f"{r['target']:>12} {met}")  # fmt: skip


def figure(path: Path, real: dict, cmp: dict) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    f = real["f"]
    fig, axes = plt.subplots(2, 1, figsize=(10, 8), sharex=True)
    for ax, name, unit in ((axes[0], "accel", "(m/s^2)^2/Hz"), (axes[1], "gyro", "(rad/s)^2/Hz")):
        for k, c in enumerate("rgb"):
            ax.semilogy(f, real[f"psd_{name}"][:, k], c, lw=0.8, label=f"real {'xyz'[k]}")
            ax.semilogy(f, cmp[f"psd_sim_{name}"][:, k], c + "--", lw=0.8,
                        label=f"sim {'xyz'[k]}")  # fmt: skip
        ax.axvspan(*BAND_HZ, color="0.92", zorder=-1)
        ax.set_ylabel(f"{name} PSD {unit}")
        ax.legend(ncol=2, fontsize=8)
        ax.grid(True, which="both", lw=0.3)
    axes[1].set_xlabel("frequency (Hz)")
    axes[0].set_title("hover: quadrotor_local.ulg (solid) and the simulator's real profile "
                      "(dashed)")  # fmt: skip
    fig.tight_layout()
    fig.savefig(path, dpi=60)
    plt.close(fig)


def _plain(v):
    if isinstance(v, np.ndarray):
        return v.tolist()
    if isinstance(v, dict):
        return {k: _plain(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [_plain(x) for x in v]
    if isinstance(v, (np.floating, np.integer, np.bool_)):
        return v.item()
    return v


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", type=Path, default=DEFAULT_LOG, help="the PX4 ULog to compare with")
    ap.add_argument("--seconds", type=float, default=60.0, help="simulated hover seconds")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, help="write the figures here")
    ap.add_argument("--png", type=Path, help="write the figure of both spectra here")
    ap.add_argument("--fit", action="store_true", help="print the fitted vibration figures")
    ap.add_argument("--compass-seeds", type=int, default=12,
                    help="vehicles drawn for the compass interference rows")  # fmt: skip
    args = ap.parse_args(argv)
    from pyulog.exceptions import ULogException

    try:
        log = load_log(args.log)
        real = analyse_real(log)
        real["compass"] = log_compass(args.log, real["windows_s"])
        real["battery"] = bat = log_power(args.log, real["windows_s"])
    except (OSError, KeyError, ValueError, IndexError, StopIteration, ULogException) as exc:
        print(f"sim_realism: error: {args.log}: cannot read the log ({exc!r})", file=sys.stderr)
        return 2
    fs = real["fs_hz"]
    win = ", ".join(f"{k} {a:.1f}-{b:.1f} s" for k, (a, b) in real["windows_s"].items())
    print(f"log: {args.log.name}, {fs:.1f} Hz, {win}, hover throttle "
          f"{real['hover_throttle']:.3f} (pairs {real['pair_throttle'][0]:.3f}, "
          f"{real['pair_throttle'][1]:.3f}), lines {real['fundamentals_hz'][0]:.1f} and "
          f"{real['fundamentals_hz'][1]:.1f} Hz, 2nd harmonics seen at "
          f"{real['harmonics_aliased_hz'][0]:.1f} and {real['harmonics_aliased_hz'][1]:.1f} Hz "
          f"(aliased); {real['hz_per_throttle'][0]:.1f} and {real['hz_per_throttle'][1]:.1f} "
          f"Hz per unit throttle", flush=True)  # fmt: skip
    print(f"log's vehicle in its hover: {bat['cells']}S battery, {bat['volts']:.1f} V, "
          f"{bat['amps']:.1f} A, {bat['watts']:.0f} W", flush=True)  # fmt: skip
    prop = propeller_check(VehicleParams())
    c = prop["ct_0.1"]
    print(f"our vehicle: hover rotor {prop['hover_rotor_hz']:.1f} Hz, "
          f"{prop['thrust_per_rotor_n']:.2f} N per rotor: at C_T 0.08-0.13 a "
          f"{prop['ct_0.13']['diameter_in']:.1f}-"
          f"{prop['ct_0.08']['diameter_in']:.1f} inch propeller (frame fits up to "
          f"{prop['max_diameter_in']:.1f}); at C_T 0.1: tip {c['tip_mps']:.0f} m/s, disk loading "
          f"{c['disk_loading_npm2']:.0f} N/m^2, ideal hover power {c['ideal_power_w']:.0f} W; "
          f"yaw torque / thrust {prop['torque_per_thrust_m']:.3f} m", flush=True)  # fmt: skip
    if args.fit:
        par = VehicleParams()
        w_hover = par.hover_pulse_ms * par.motor_gain_rad_s_per_ms  # (3.1) at steady state
        print(json.dumps(fit_profile(real, fs, w_hover), indent=1))
    sim = run_sim(fs, args.seconds, args.seed)
    sim["compass"] = sim_compass(fs, range(args.seed, args.seed + args.compass_seeds))
    cmp = compare(real, sim, fs)
    rows = table(real, sim, cmp)
    print_table(rows)
    if args.png:
        figure(args.png, real, cmp)
    if args.json:
        keep = {k: v for k, v in real.items() if k not in ("f", "psd_accel", "psd_gyro")}
        out = {"rows": rows, "real": keep, "propeller": prop, "sim": {k: v for k, v in sim.items()
               if k not in ("gyro", "accel")},
               "compare": {k: v for k, v in cmp.items() if not k.startswith("psd_")}}  # fmt: skip
        args.json.write_text(json.dumps(_plain(out), indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
