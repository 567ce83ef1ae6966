"""The receive path of a C firmware: the signal unpacking that cantools generates from
dbc/shockbench.dbc (`python -m cantools generate_c_source`) and c/shockbench_e2e.h (E2E
profile 2), against cantools' Python decoder and dbc/e2e.py, on the plant's frames and the
ECU's own output frames of a short drive, with lost, repeated, CRC-corrupted, short and
missing frames; built with -fsanitize=undefined."""

from __future__ import annotations

import random
import subprocess
import sys
from pathlib import Path

import can
import pytest
from cantools.database.can.c_source import camel_to_snake_case

from dbc import e2e, load_database
from plant.frames import write_log
from plant.scenario import Scenario
from plant.sim import run
from tests.c_build import build_driver, needs_cc
from tools.replay import replay_file

pytestmark = needs_cc

DB = load_database()
E2E_STATUS = list(e2e.E2EStatus)  # the C enum's order


def _driver_source() -> str:
    """A driver that, per input line `ID LEN BYTES...` (or `N ID`: nothing arrived), unpacks
    the frame with the generated code and checks it with the stream's E2E receiver."""
    cases = []
    inits = []
    for i, m in enumerate(DB.messages):
        name = camel_to_snake_case(m.name)
        fields = " ".join(f'printf("%lld ", (long long)msg.{camel_to_snake_case(s.name)});'
                          for s in m.signals)
        cases.append(f"""        case {m.frame_id}: {{
            struct shockbench_{name}_t msg;
            if (shockbench_{name}_unpack(&msg, data, (size_t)len) != 0) {{
                printf("unpack-error ");
            }} else {{ {fields} }}
            st = sb_e2e_check(&rx[{i}], data, len);
            printf("| %d %u %u\\n", st, (unsigned)rx[{i}].lost_frames,
                   len >= 2 ? (unsigned)sb_e2e_p02_crc(data, len, rx[{i}].data_id_base) : 0u);
            break;
        }}""")
        inits.append(f"    ids[{i}] = {m.frame_id}; "
                     f"sb_e2e_receiver_init(&rx[{i}], {e2e.data_id_base(m.name)}, max_delta);")
    n = len(DB.messages)
    return f"""
#include <stdio.h>
#include <stdint.h>
#include "shockbench.h"
#include "shockbench_e2e.h"

int main(int argc, char **argv) {{
    sb_e2e_receiver_t rx[{n}];
    long ids[{n}];
    uint8_t max_delta = (uint8_t)(argc > 1 ? argv[1][0] - '0' : 1);
    char kind[4];
    long id;
    int len, i, st;
    uint8_t data[8];
{chr(10).join(inits)}
    while (scanf("%3s %ld", kind, &id) == 2) {{
        if (kind[0] == 'N') {{
            for (i = 0; i < {n}; i++) if (ids[i] == id) break;
            st = sb_e2e_check(&rx[i], 0, 0);
            printf("| %d %u\\n", st, (unsigned)rx[i].lost_frames);
            continue;
        }}
        if (scanf("%d", &len) != 1 || len < 0 || len > 8) return 2;
        for (i = 0; i < len; i++) {{
            unsigned v;
            if (scanf("%x", &v) != 1) return 2;
            data[i] = (uint8_t)v;
        }}
        switch (id) {{
{chr(10).join(cases)}
        default: return 3;
        }}
    }}
    return 0;
}}
"""


@pytest.fixture(scope="module")
def driver(tmp_path_factory: pytest.TempPathFactory):
    tmp = tmp_path_factory.mktemp("c_dbc")
    gen = subprocess.run([sys.executable, "-m", "cantools", "generate_c_source",
                          str(Path(__file__).resolve().parents[1] / "dbc" / "shockbench.dbc"),
                          "-o", str(tmp)], capture_output=True, text=True)
    assert gen.returncode == 0, gen.stderr
    src = _driver_source()
    # the generated unpack code and the driver in one translation unit
    src = src.replace('#include "shockbench.h"',
                      f'#include "shockbench.h"\n#include "{tmp}/shockbench.c"')
    return build_driver(src, tmp, "dbc_driver", include=tmp)


@pytest.fixture(scope="module")
def frames(tmp_path_factory: pytest.TempPathFactory) -> list[can.Message]:
    """A 12 s drive's frames (every message the plant sends) and the ECU's outputs for it."""
    path = tmp_path_factory.mktemp("c_dbc_log") / "drive.log"
    write_log(run(Scenario(road_class="C", speed_kph=70.0, duration_s=12.0, seed=2,
                           model="full", health=(0.7, 1.0, 1.0, 1.0))), path)
    inputs = [m for m in can.LogReader(path) if not m.is_error_frame]
    outputs = replay_file(path, keep_outputs=True, engine="streaming").outputs
    assert {m.arbitration_id for m in inputs + outputs} == {m.frame_id for m in DB.messages}
    return inputs + list(outputs)


def _expected(script: list, max_delta: int) -> list[str]:
    rx = {m.frame_id: e2e.E2EReceiver(m.name, max_delta) for m in DB.messages}
    out = []
    for item in script:
        if item[0] == "N":
            st = rx[item[1]].check(None)
            out.append(f"| {E2E_STATUS.index(st)} {rx[item[1]].lost_frames}")
            continue
        fid, data = item
        msg = DB.get_message_by_frame_id(fid)
        try:
            sig = msg.decode(data, decode_choices=False, scaling=False)
            fields = "".join(f"{int(sig[s.name])} " for s in msg.signals)
        except Exception:  # noqa: BLE001 - cantools raises its own types for short data
            fields = "unpack-error "
        st = rx[fid].check(data)
        crc = e2e.profile2_crc(data, e2e.data_ids(msg.name)[data[1] & 15]) if len(data) >= 2 \
            else 0
        out.append(f"{fields}| {E2E_STATUS.index(st)} {rx[fid].lost_frames} {crc}")
    return out


def _script(frames: list[can.Message], faults: bool) -> list:
    rng = random.Random(7)
    script: list = []
    for m in frames:
        data = bytes(m.data)
        if faults:
            u = rng.random()
            if u < 0.02:
                continue  # lost
            if u < 0.03:
                script.append((m.arbitration_id, data))  # repeated
            elif u < 0.04:
                data = bytes([data[0] ^ 0x10]) + data[1:]  # CRC corrupted
            elif u < 0.045:
                script.append(("N", m.arbitration_id))  # nothing arrived
            elif u < 0.047:
                data = data[:1]  # too short for E2E
        script.append((m.arbitration_id, data))
    return script


def _lines(script: list) -> str:
    return "\n".join(f"N {x[1]}" if x[0] == "N" else
                     f"F {x[0]} {len(x[1])} {' '.join(f'{b:02x}' for b in x[1])}"
                     for x in script) + "\n"


@pytest.mark.parametrize("faults,max_delta", [(False, 1), (True, 1), (True, 3)])
def test_generated_unpacking_and_e2e_match_the_python(driver, frames, faults: bool,
                                                       max_delta: int) -> None:
    script = _script(frames, faults)
    got = subprocess.run([str(driver), str(max_delta)], input=_lines(script),
                         capture_output=True, text=True, timeout=120)
    assert got.returncode == 0 and not got.stderr, got.stderr[:2000]
    have = got.stdout.splitlines()
    want = _expected(script, max_delta)
    assert len(have) == len(want)
    for k, (a, b) in enumerate(zip(have, want, strict=True)):
        assert a.split() == b.split(), f"line {k} ({script[k]}): C {a!r}, Python {b!r}"
    statuses = {int(line.split("|")[1].split()[0]) for line in have}
    if faults:
        assert statuses == {0, 1, 2, 3, 4} if max_delta == 1 else {0, 1, 3, 4} <= statuses
    else:
        assert statuses == {0}


def test_protect_in_c_gives_the_senders_crc(driver, frames) -> None:
    """Every frame's CRC byte as the C recomputes it equals the sent one (the senders'
    E2ESender in Python), for every message of the DBC."""
    script = [(m.arbitration_id, bytes(m.data)) for m in frames]
    got = subprocess.run([str(driver), "1"], input=_lines(script), capture_output=True,
                         text=True, timeout=120).stdout.splitlines()
    for (fid, data), line in zip(script, got, strict=True):
        assert int(line.split("|")[1].split()[2]) == data[0], hex(fid)
