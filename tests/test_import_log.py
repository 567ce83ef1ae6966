"""`shockbench import-log`: a log under another car's DBC (tests/fixtures/foreign_car.dbc:
other ids, Intel and Motorola signals, an extended id, a down-pointing axis, speed at
50 Hz, a clock that drifts, frames jittered by up to 0.8 ms) gives the frames the plant
itself sends for the same samples; lost or undecodable frames leave their ticks out
instead of being filled in; resampling meets the analytic sine; bad mappings and logs are
one-line errors."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace

import can
import cantools
import numpy as np
import pytest

from dbc import STANDARD_GRAVITY_MPS2, codec
from plant.frames import iter_frames, write_log
from plant.scenario import Scenario
from plant.sim import run
from tools import cli
from tools.replay import read_log, replay_file

FIXTURES = Path(__file__).resolve().parent / "fixtures"
DBC = FIXTURES / "foreign_car.dbc"
DB = cantools.database.load_file(DBC)
CORNERS = ("fl", "fr", "rl", "rr")
SIGNALS = ["speed_kph=ESP_SPEED.VEH_SPEED"] + [
    f"body_{c}=BODY_ACC.AZ_{c.upper()}" for c in CORNERS] + [
    "wheel_fl=WHEEL_ACC_F.AZ_WHL_FL", "wheel_fr=WHEEL_ACC_F.AZ_WHL_FR",
    "wheel_rl=-WHEEL_ACC_R.AZ_WHL_RL", "wheel_rr=WHEEL_ACC_R.AZ_WHL_RR"]
RIDE_SIGNALS = [f"ride_{c}=RIDE_LEVEL.LEVEL_{c.upper()}" for c in CORNERS]
WORN = Scenario(road_class="C", speed_profile="ramp:30:90:20", duration_s=90.0, sensor="mems",
                health=(0.6, 1.0, 1.0, 0.7), seed=3)


def synthetic(n: int, seed: int = 4) -> SimpleNamespace:
    rng = np.random.default_rng(seed)
    return SimpleNamespace(
        time_s=np.arange(n) / 200.0, speed_kph=np.round(np.linspace(30.0, 90.0, n) * 128) / 128,
        corners=CORNERS,
        body_raw={c: (2048 + rng.integers(-400, 400, n)).astype(np.int16) for c in CORNERS},
        wheel_raw={c: (2048 + rng.integers(-5000, 5000, n)).astype(np.int16) for c in CORNERS},
        ride_raw={c: np.rint(300 * np.sin(2 * np.pi * 0.7 * np.arange(n) / 200.0 + k))
                  .astype(np.int16) for k, c in enumerate(CORNERS)})  # smooth, like travel


def foreign_frames(result: SimpleNamespace, seed: int = 1, jitter_s: float = 0.0008,
                   drift: float = 80e-6, jitter_slow: bool = False,
                   skip: Callable[[str, int], bool] = lambda name, i: False,
                   channel: str = "can1", rear_offset_s: float = 0.0006) -> list[can.Message]:
    """The car's own frames for the plant's samples: accelerometers every tick (three
    messages, 0.2-0.6 ms into the cycle, each jittered), speed and ride level every 4th
    tick, a climate frame every 100th, stamped by a logger clock that starts at 1000 s and
    runs `drift` fast."""
    rng = np.random.default_rng(seed)
    frames = []

    def add(name: str, i: int, offset_s: float, values: dict, jitter: float) -> None:
        if skip(name, i):
            return
        msg = DB.get_message_by_name(name)
        t = (1000.0 + result.time_s[i] + offset_s) * (1 + drift) + rng.uniform(-jitter, jitter)
        frames.append(can.Message(timestamp=t, arbitration_id=msg.frame_id,
                                  is_extended_id=msg.is_extended_frame, channel=channel,
                                  data=DB.encode_message(name, values)))

    for i in range(len(result.time_s)):
        b = {c: int(result.body_raw[c][i]) / 2048 for c in CORNERS}
        w = {c: int(result.wheel_raw[c][i]) / 2048 for c in CORNERS}
        add("BODY_ACC", i, 0.0002, {f"AZ_{c.upper()}": b[c] for c in CORNERS}, jitter_s)
        add("WHEEL_ACC_F", i, 0.0004, {"ALIVE": i % 256, "AZ_WHL_FL": w["fl"],
                                       "AZ_WHL_FR": w["fr"]}, jitter_s)
        add("WHEEL_ACC_R", i, rear_offset_s, {"AZ_WHL_RL": -w["rl"], "AZ_WHL_RR": w["rr"]},
            jitter_s)
        slow = jitter_s if jitter_slow else 0.0
        if i % 4 == 0:
            add("ESP_SPEED", i, 0.0002, {"VEH_SPEED": float(result.speed_kph[i]),
                                         "VEH_SPEED_QF": 3}, slow)
            if hasattr(result, "ride_raw"):
                add("RIDE_LEVEL", i, 0.0002, {f"LEVEL_{c.upper()}": int(result.ride_raw[c][i])
                                              * 0.05 for c in CORNERS}, slow)
        if i % 100 == 0:
            add("CLIMATE", i, 0.001, {"CABIN_TEMP": 21.0}, 0.0)
    frames.sort(key=lambda m: m.timestamp)
    return frames


def write(frames: list[can.Message], path: Path) -> Path:
    with can.Logger(path) as log:
        for f in frames:
            log.on_message_received(f)
    return path


def import_log(src: Path, out: Path, *extra: str, ride: bool = True) -> int:
    args = ["import-log", str(src), "--dbc", str(DBC), "-o", str(out)]
    for s in SIGNALS + (RIDE_SIGNALS if ride else []):
        args += ["--signal", s]
    return cli.main(args + list(extra))


def frame_data(frames) -> list[tuple[int, bytes]]:
    return [(m.arbitration_id, bytes(m.data)) for m in frames]


@pytest.mark.parametrize("suffix, drift", [(".blf", 80e-6), (".asc", 80e-6), (".log", 80e-6),
                                           (".blf", -80e-6)])  # the logger's clock fast, slow
def test_a_foreign_log_gives_exactly_the_plants_frames(tmp_path: Path, suffix: str,
                                                       drift: float,
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    result = synthetic(1200)
    src = write(foreign_frames(result, drift=drift), tmp_path / f"car{suffix}")
    out = tmp_path / "imported.log"
    assert import_log(src, out) == 0
    printed = capsys.readouterr().out
    assert ("1200 samples, with a frame missing: none -> 1200 ticks at 200 Hz, ACCEL frames "
            "left out around the missing ones: none") in printed
    assert "12 ids not mapped" in printed
    got = list(read_log(out))
    assert frame_data(got[:-1]) == frame_data(iter_frames(result))
    assert codec.decode(got[-1]).signals["IGNITION"] == 0


def test_a_message_sent_late_in_its_cycle_is_the_same_sample(tmp_path: Path) -> None:
    """The rear wheel frames leave 2.4 ms into the 5 ms cycle, +-0.8 ms: nearer the next
    slot than their own for a third of them, until the message's phase is removed."""
    result = synthetic(1200)
    src = write(foreign_frames(result, rear_offset_s=0.0024), tmp_path / "car.blf")
    out = tmp_path / "imported.log"
    assert import_log(src, out) == 0
    assert frame_data(list(read_log(out))[:-1]) == frame_data(iter_frames(result))


def test_lost_and_undecodable_frames_leave_their_ticks_out(tmp_path: Path,
                                                           capsys: pytest.CaptureFixture[str]
                                                           ) -> None:
    result = synthetic(1200)
    lost = {("BODY_ACC", 300), ("BODY_ACC", 301), ("BODY_ACC", 302), ("WHEEL_ACC_F", 700)}
    frames = foreign_frames(result, skip=lambda name, i: (name, i) in lost)
    short = next(k for k, m in enumerate(frames) if m.arbitration_id == 0x3A2
                 and abs(m.timestamp - 1000.0 * (1 + 80e-6) - 900 / 200) < 0.002)
    frames[short].data = frames[short].data[:3]  # a 3-byte WHEEL_ACC_R: cantools refuses it
    frames[short].dlc = 3
    src = write(frames, tmp_path / "car.blf")
    out = tmp_path / "imported.log"
    assert import_log(src, out) == 0
    printed = capsys.readouterr().out
    assert "with a frame missing: fl 4, fr 4, rl 4, rr 4" in printed
    assert "left out around the missing ones: fl 4, fr 4, rl 4, rr 4" in printed
    assert "undecodable frames: WHEEL_ACC_R 1" in printed
    missing = {"fl": {300, 301, 302, 700}, "fr": {300, 301, 302, 700},
               "rl": {300, 301, 302, 900}, "rr": {300, 301, 302, 900}}
    corner_of = {codec.message(f"ACCEL_{c.upper()}").frame_id: c for c in CORNERS}
    want = [m for m in iter_frames(result)
            if m.arbitration_id not in corner_of
            or codec.decode(m).signals["SAMPLE_TICK"] not in missing[corner_of[m.arbitration_id]]]
    assert frame_data(list(read_log(out))[:-1]) == frame_data(want)
    # the ECU counts them as lost frames, as on a bus that drops them
    replayed = replay_file(out)
    # (after 3 lost, the next counter jumps by 4: beyond the E2E tolerance, one frame a corner)
    assert replayed.e2e_errors == 4 and replayed.frames_used == len(want) + 1 - 4


def test_1000hz_sine_resamples_to_the_analytic_values_and_a_lost_frame_costs_only_the_filter(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """Accelerometers at 1 kHz: the 200 Hz ticks meet the analytic sine wherever the
    anti-alias filter reaches no lost frame; around the one lost frame the ticks within the
    filter's half-length are left out, and no more."""
    from tools.csv_import import anti_alias_fir

    rate_hz, n = 1000.0, 4000
    t = np.arange(n) / rate_hz
    body = STANDARD_GRAVITY_MPS2 + 3.0 * np.sin(2 * np.pi * 5.0 * t)
    wheel = STANDARD_GRAVITY_MPS2 + 20.0 * np.sin(2 * np.pi * 12.0 * t + 0.3)
    lost_slot = 2000
    frames = []
    for i in range(n):
        stamp = 50.0 + t[i] + 0.0001 * ((i * 7) % 3 - 1)  # +-0.1 ms
        if i != lost_slot:
            frames.append(can.Message(timestamp=stamp, arbitration_id=0x3A0, data=DB.encode_message(
                "BODY_ACC", {"AZ_FL": body[i] / STANDARD_GRAVITY_MPS2, "AZ_FR": 1.0,
                             "AZ_RL": 1.0, "AZ_RR": 1.0}), is_extended_id=False))
        frames.append(can.Message(timestamp=stamp + 0.0002, arbitration_id=0x3A1,
                                  data=DB.encode_message("WHEEL_ACC_F", {
                                      "ALIVE": 0, "AZ_WHL_FL": wheel[i] / STANDARD_GRAVITY_MPS2,
                                      "AZ_WHL_FR": 1.0}), is_extended_id=False))
        if i % 20 == 0:
            frames.append(can.Message(timestamp=stamp, arbitration_id=0x1F0,
                                      data=DB.encode_message("ESP_SPEED", {
                                          "VEH_SPEED": 60.0, "VEH_SPEED_QF": 3}),
                                      is_extended_id=False))
    src = write(frames, tmp_path / "kHz.log")
    out = tmp_path / "out.log"
    assert cli.main(["import-log", str(src), "--dbc", str(DBC), "-o", str(out),
                     "--signal", "speed_kph=ESP_SPEED.VEH_SPEED",
                     "--signal", "body_fl=BODY_ACC.AZ_FL",
                     "--signal", "wheel_fl=WHEEL_ACC_F.AZ_WHL_FL"]) == 0
    assert "replay with --corners FL" in capsys.readouterr().out
    fl = codec.message("ACCEL_FL").frame_id
    ticks, b_counts, w_counts = [], [], []
    for m in read_log(out):
        if m.arbitration_id == fl:
            s = codec.decode(m).signals
            ticks.append(s["SAMPLE_TICK"])
            b_counts.append(s["BODY_ACCEL"])
            w_counts.append(s["WHEEL_ACCEL"])
    ticks_a = np.array(ticks)
    tick_s = ticks_a / 200.0
    half_s = (len(anti_alias_fir(1, 5, rate_hz, 200)) - 1) / 2 / rate_hz
    lost_s = lost_slot / rate_hz
    expected_out = {k for k in range(int(3.999 * 200) + 1) if abs(k / 200 - lost_s) <= half_s}
    assert set(range(int(3.999 * 200) + 1)) - set(ticks) == expected_out
    assert 0 < len(expected_out) < 60
    lsb = STANDARD_GRAVITY_MPS2 / 2048
    inner = (tick_s > 0.2) & (tick_s < 3.8)
    b_want = (STANDARD_GRAVITY_MPS2 + 3.0 * np.sin(2 * np.pi * 5.0 * tick_s)) / lsb
    w_want = (STANDARD_GRAVITY_MPS2 + 20.0 * np.sin(2 * np.pi * 12.0 * tick_s + 0.3)) / lsb
    assert np.max(np.abs(np.array(b_counts) - b_want)[inner]) <= 2.0
    assert np.max(np.abs(np.array(w_counts) - w_want)[inner]) <= 2.0


def software_stamps(t: np.ndarray, latency_max_s: float, seed: int) -> np.ndarray:
    """Receive times stamped by a host: a random delivery latency per frame, frames kept in
    order (a late frame holds back the next ones, as a receive queue does)."""
    stamps = t + np.random.default_rng(seed).uniform(0.0, latency_max_s, len(t))
    return np.maximum.accumulate(stamps + np.arange(len(t)) * 1e-9)


def counted_khz_log(path: Path, lost: set[int], n: int = 4000,
                    repeat_at: int | None = None) -> tuple[Path, np.ndarray, np.ndarray]:
    """FL body (BODY_ACC_HS, 4-bit CTR) and wheel (WHEEL_ACC_F, 8-bit ALIVE) at 1 kHz,
    stamped by a host with 0-1.8 ms of latency each (python-can on SocketCAN without
    hardware timestamps jitters by about +-0.9 ms: hardbyte/python-can#1881), so frames lie
    nearer a neighbour's slot than their own; the body frames of `lost` not logged."""
    t = np.arange(n) / 1000.0
    body = STANDARD_GRAVITY_MPS2 + 3.0 * np.sin(2 * np.pi * 5.0 * t)
    wheel = STANDARD_GRAVITY_MPS2 + 20.0 * np.sin(2 * np.pi * 12.0 * t + 0.3)
    body_s, wheel_s = (50.0 + software_stamps(t, 0.0018, seed) for seed in (1, 2))
    frames = []
    for i in range(n):
        if i not in lost:
            frames.append(can.Message(timestamp=float(body_s[i]), arbitration_id=0x3B0,
                                      is_extended_id=False, data=DB.encode_message(
                                          "BODY_ACC_HS", {"AZ_HS_FL": body[i] / 9.80665,
                                                          "CTR": i % 16})))
            if i == repeat_at:
                frames.append(frames[-1])
        frames.append(can.Message(timestamp=float(wheel_s[i]), arbitration_id=0x3A1,
                                  is_extended_id=False, data=DB.encode_message(
                                      "WHEEL_ACC_F", {"ALIVE": i % 256, "AZ_WHL_FR": 1.0,
                                                      "AZ_WHL_FL": wheel[i] / 9.80665})))
        if i % 20 == 0:
            frames.append(can.Message(timestamp=float(body_s[i]), arbitration_id=0x1F0,
                                      is_extended_id=False, data=DB.encode_message(
                                          "ESP_SPEED", {"VEH_SPEED": 60.0, "VEH_SPEED_QF": 3})))
    frames.sort(key=lambda m: m.timestamp)
    return write(frames, path), body, wheel


COUNTED = ["--signal", "speed_kph=ESP_SPEED.VEH_SPEED", "--signal", "body_fl=BODY_ACC_HS.AZ_HS_FL",
           "--signal", "wheel_fl=WHEEL_ACC_F.AZ_WHL_FL"]


def test_alive_counters_place_frames_whose_timestamps_jitter_by_a_period(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """With --counter the frames take their slots from their counters: the 200 Hz ticks meet
    the analytic sine, and the lost frames (one, and a run of 40: more than two turns of the
    4-bit counter) cost exactly the ticks whose filter reaches them. Without it the import
    is refused and names --counter."""
    from tools.csv_import import anti_alias_fir

    lost = {1000} | set(range(2500, 2540))
    src, _, _ = counted_khz_log(tmp_path / "kHz.log", lost)
    out = tmp_path / "out.log"
    base = ["import-log", str(src), "--dbc", str(DBC), "-o", str(out)] + COUNTED
    assert cli.main(base) == 2
    err = capsys.readouterr().err
    assert "give it with --counter" in err and len(err.strip().splitlines()) == 1
    assert cli.main(base + ["--counter", "BODY_ACC_HS.CTR", "--counter",
                            "WHEEL_ACC_F.ALIVE"]) == 0
    capsys.readouterr()
    fl = codec.message("ACCEL_FL").frame_id
    rows = [codec.decode(m).signals for m in read_log(out) if m.arbitration_id == fl]
    tick_s = np.array([r["SAMPLE_TICK"] for r in rows]) / 200.0
    half_s = (len(anti_alias_fir(1, 5, 1000.0, 200)) - 1) / 2 / 1000.0
    lost_s = np.array(sorted(lost)) / 1000.0
    expected_out = {k for k in range(800) if (np.abs(k / 200 - lost_s) <= half_s).any()}
    assert set(range(800)) - {int(round(x * 200)) for x in tick_s} == expected_out
    lsb = STANDARD_GRAVITY_MPS2 / 2048
    inner = (tick_s > 0.2) & (tick_s < 3.8)
    b_want = (STANDARD_GRAVITY_MPS2 + 3.0 * np.sin(2 * np.pi * 5.0 * tick_s)) / lsb
    w_want = (STANDARD_GRAVITY_MPS2 + 20.0 * np.sin(2 * np.pi * 12.0 * tick_s + 0.3)) / lsb
    assert np.max(np.abs(np.array([r["BODY_ACCEL"] for r in rows]) - b_want)[inner]) <= 2.0
    assert np.max(np.abs(np.array([r["WHEEL_ACCEL"] for r in rows]) - w_want)[inner]) <= 2.0


@pytest.mark.parametrize("counter, message", [
    (["BODY_ACC_HS.CTR"], "repeats the counter 11 of the frame before (a message logged "
                          "twice"),
    (["BODY_ACC.AZ_FL"], "--counter BODY_ACC.AZ_FL: BODY_ACC carries no mapped accelerometer "
                         "signal"),
    (["BODY_ACC_HS.COUNT"], "--counter BODY_ACC_HS.COUNT: message BODY_ACC_HS has no signal "
                            "'COUNT'"),
    (["BODY_ACC_HS"], "--counter 'BODY_ACC_HS': expected MESSAGE.SIGNAL"),
])
def test_bad_counters_are_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                          counter: list[str], message: str) -> None:
    src, _, _ = counted_khz_log(tmp_path / "kHz.log", set(), n=400, repeat_at=299)
    args = ["import-log", str(src), "--dbc", str(DBC), "-o", str(tmp_path / "x.log")] + COUNTED
    for c in counter:
        args += ["--counter", c]
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err


@pytest.fixture(scope="module")
def worn_drive() -> SimpleNamespace:
    return run(WORN)


def test_a_worn_drive_logged_by_another_car_replays_to_the_plants_verdicts(
        worn_drive: SimpleNamespace, tmp_path: Path) -> None:
    """The worn plant drive, logged under the foreign DBC with every frame jittered (speed
    and ride level too) and the clock drifting, replays to exactly the result of the plant's
    own log; with 5 rear wheel frames lost the worn corners are still confirmed and no
    healthy one is."""
    own = tmp_path / "own.log"
    write_log(worn_drive, own)
    want = replay_file(own).as_json()
    assert want["corners"]["FL"]["service_damper"] and want["corners"]["RR"]["service_damper"]
    src = write(foreign_frames(worn_drive, jitter_slow=True), tmp_path / "car.blf")
    out = tmp_path / "imported.log"
    assert import_log(src, out) == 0
    got = replay_file(out).as_json()
    assert got["corners"] == want["corners"] and got["ticks"] == want["ticks"]

    rng = np.random.default_rng(5)
    lost = set(rng.integers(0, len(worn_drive.time_s), 5).tolist())
    frames = foreign_frames(worn_drive, jitter_slow=True,
                            skip=lambda name, i: name == "WHEEL_ACC_R" and i in lost)
    assert import_log(write(frames, tmp_path / "lossy.blf"), out) == 0
    got = replay_file(out).as_json()
    assert [got["corners"][c]["service_damper"] for c in ("FL", "FR", "RL", "RR")] == \
        [True, False, False, True]


def mapped(signals: list[str], replace: dict[str, str]) -> list[str]:
    out = []
    for s in signals:
        name = s.split("=")[0]
        if name in replace:
            if replace[name]:
                out.append(f"{name}={replace[name]}")
        else:
            out.append(s)
    return out


@pytest.mark.parametrize("signals, extra, message", [
    (mapped(SIGNALS, {"body_fl": "BODY_AC.AZ_FL"}), [],
     "the DBC has no message 'BODY_AC' (did you mean BODY_ACC"),
    (mapped(SIGNALS, {"body_fl": "BODY_ACC.AZFL"}), [],
     "message BODY_ACC has no signal 'AZFL' (did you mean AZ_FL"),
    (mapped(SIGNALS, {"wheel_fr": ""}), [], "corner fr: --signal wheel_fr=MESSAGE.SIGNAL is "
                                            "missing"),
    (mapped(SIGNALS, {"speed_kph": ""}), [], "--signal speed_kph=MESSAGE.SIGNAL is required"),
    (mapped(SIGNALS, {"speed_kph": "ESP_SPEED.VEH_SPEED_QF"}), [],
     "the DBC gives no unit; name it with --speed-unit"),
    (mapped(SIGNALS, {"wheel_rl": "WHEEL_ACC_R.AZ_WHL_RL"}), [],
     "so this axis points down: negate it (--signal wheel_rl=-WHEEL_ACC_R.AZ_WHL_RL)"),
    (SIGNALS + ["body_xx=BODY_ACC.AZ_FL"], [], "unknown name 'body_xx'"),
    (SIGNALS + ["body_fl=BODY_ACC.AZ_FR"], [], "--signal body_fl: given twice"),
    (SIGNALS + ["ride_fl=RIDE_LEVEL"], [], "expected NAME=[-]MESSAGE.SIGNAL"),
    (SIGNALS, ["--source-channel", "can7"], "no frame of ESP_SPEED (id 0x1f0) carries "
                                            "VEH_SPEED for speed_kph on channel can7"),
])
def test_bad_mappings_are_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                          signals: list[str], extra: list[str],
                                          message: str) -> None:
    src = write(foreign_frames(synthetic(200)), tmp_path / "car.blf")
    args = ["import-log", str(src), "--dbc", str(DBC), "-o", str(tmp_path / "x.log")]
    for s in signals:
        args += ["--signal", s]
    assert cli.main(args + extra) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "x.log").exists()


def slower_rear(frames: list[can.Message]) -> list[can.Message]:
    kept, seen = [], 0
    for m in frames:
        if m.arbitration_id == 0x3A2:
            seen += 1
            if seen % 2:
                continue
        kept.append(m)
    return kept


def logged_twice(frames: list[can.Message]) -> list[can.Message]:
    k = next(i for i, m in enumerate(frames) if m.arbitration_id == 0x3A1 and i > 300)
    return frames[:k + 1] + [frames[k]] + frames[k + 1:]


def on_two_channels(frames: list[can.Message]) -> list[can.Message]:
    copy = [can.Message(timestamp=m.timestamp + 0.00005, arbitration_id=m.arbitration_id,
                        is_extended_id=m.is_extended_id, data=m.data, channel="can2")
            for m in frames]
    return sorted(frames + copy, key=lambda m: m.timestamp)


def every_other_tick(frames: list[can.Message]) -> list[can.Message]:
    kept, count = [], {}
    for m in frames:
        count[m.arbitration_id] = count.get(m.arbitration_id, 0) + 1
        if m.arbitration_id in (0x3A0, 0x3A1, 0x3A2) and count[m.arbitration_id] % 4:
            continue
        kept.append(m)
    return kept


def two_drives(frames: list[can.Message]) -> list[can.Message]:
    later = [can.Message(timestamp=m.timestamp + 3600.0, arbitration_id=m.arbitration_id,
                         is_extended_id=m.is_extended_id, data=m.data, channel=m.channel)
             for m in frames]
    return frames + later


@pytest.mark.parametrize("change, message", [
    (slower_rear, "wheel_rl (-WHEEL_ACC_R.AZ_WHL_RL) is sent at 99.99 Hz, body_fl "
                  "(BODY_ACC.AZ_FL) at 200 Hz: the accelerometer signals must share one rate"),
    (logged_twice, "fall in one sample slot of the 200 Hz grid"),
    (on_two_channels, "is on channels can1, can2: pick one with --source-channel"),
    (every_other_tick, "body_fl (BODY_ACC.AZ_FL): sample rate 50 Hz is below 100 Hz"),
    (two_drives, "(more than 60 s: two drives in one log?); import each drive on its own"),
])
def test_bad_logs_are_one_line_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str],
                                      change: Callable[[list[can.Message]], list[can.Message]],
                                      message: str) -> None:
    src = write(change(foreign_frames(synthetic(400), jitter_s=0.0003)), tmp_path / "car.log")
    assert import_log(src, tmp_path / "x.log") == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err


@pytest.mark.parametrize("suffix, channel", [(".log", "can2"), (".blf", "2")])
def test_the_source_channel_picks_one_bus_of_several(tmp_path: Path, suffix: str,
                                                     channel: str) -> None:
    """By the name the log gives the channel (a BLF numbers its channels)."""
    result = synthetic(400)
    src = write(on_two_channels(foreign_frames(result)), tmp_path / f"car{suffix}")
    out = tmp_path / "imported.log"
    assert import_log(src, out, "--source-channel", channel) == 0
    assert frame_data(list(read_log(out))[:-1]) == frame_data(iter_frames(result))


def test_a_file_that_is_not_a_dbc_is_a_one_line_error(tmp_path: Path,
                                                     capsys: pytest.CaptureFixture[str]) -> None:
    src = write(foreign_frames(synthetic(100)), tmp_path / "car.blf")
    bad = tmp_path / "car.dbc"
    bad.write_text("BO_ 12 this is not a dbc\n SG_ ???\n")
    args = ["import-log", str(src), "--dbc", str(bad), "-o", str(tmp_path / "x.log")]
    for s in SIGNALS:
        args += ["--signal", s]
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert "not a database cantools can read" in err and len(err.strip().splitlines()) == 1


def test_the_benchmarks_log_imports_whole(tmp_path: Path) -> None:
    """benchmarks/bench_import_log.py's 1 kHz log: every frame a sample, none missing."""
    from tests.benchmark_module import load_benchmark
    from tools.log_import import import_log as import_log_api
    from tools.log_import import parse_signal_map

    bench = load_benchmark("bench_import_log")
    src = tmp_path / "car.blf"
    frames = bench.write_foreign_log(src, 3.0, 1000.0)
    assert frames == 3 * 3000 + 2 * 150 + 6
    result = import_log_api(src, DB, parse_signal_map(bench.SIGNALS))
    assert result.input_slots == 3000 and sum(result.incomplete_slots.values()) == 0
    assert len(result.samples.time_s) == 600 and all(p.all() for p in result.present.values())
    assert result.stats.other_frames == 6


def test_list_shows_the_logs_messages_rates_and_signals(tmp_path: Path,
                                                       capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    frames = foreign_frames(synthetic(400), jitter_s=0.0)
    frames = [m for m in frames if m.arbitration_id != 0x500]  # no CLIMATE frame
    frames.append(can.Message(timestamp=frames[-1].timestamp, arbitration_id=0x7FF,
                              is_extended_id=False, data=b"\x01", channel="can1"))
    src = write(frames, tmp_path / "car.log")
    assert cli.main(["import-log", str(src), "--dbc", str(DBC), "--list"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].endswith("1401 frames, 6 ids (per channel), 0 malformed lines")
    assert out[1] == "  0x3A0 BODY_ACC: 400 frames 200 Hz on can1"
    assert "      BODY_ACC.AZ_FL  [g] scale 0.000488281" in out
    assert "      WHEEL_ACC_F.ALIVE  [no unit] scale 1" in out
    assert "  0x18FF5234 RIDE_LEVEL: 100 frames 50 Hz on can1" in out
    assert "  0x7FF (not in the DBC): 1 frames on can1" in out
    assert out[-1] == "  in the DBC, not in the log: BODY_ACC_HS, CLIMATE"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["car.log"]  # wrote nothing


def test_without_list_the_output_is_required(tmp_path: Path,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    src = write(foreign_frames(synthetic(100)), tmp_path / "car.log")
    args = ["import-log", str(src), "--dbc", str(DBC)]
    for sig in SIGNALS:
        args += ["--signal", sig]
    assert cli.main(args) == 2
    assert "-o/--output OUT.log is required (or --list)" in capsys.readouterr().err
