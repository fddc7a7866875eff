#!/usr/bin/env python3
"""Writes the seed corpora of the fuzz targets (fuzz/corpus/<target>/), small
valid inputs that the fuzzers mutate. Run from anywhere; rewrites the
corpora whole (deterministic output).

- datagram: one valid datagram of every message type of protocol 1.0
  (net/PROTOCOL.md), built from the spec's layouts, plus near misses
  (another major version, a newer minor with a longer header and payload, a
  short payload, trailing bytes);
- sensor_model, daemon_config, render_scenario, calib_*: the repository's
  example files (testdata/, firmware/deploy/), cut short where they are long;
- pipeline: synthetic laser-line ROI images (a Gaussian stripe with a gap)
  in fuzz_pipeline.cpp's input layout, 8- and 16-bit."""
import math
import os
import shutil
import struct

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
CORPUS = os.path.join(HERE, "corpus")

# type: 1.0 payload size
SIZES = {1: 16, 2: 144, 3: 32, 4: 64, 5: 8, 6: 344, 7: 16, 8: 112, 9: 8}


def header(typ, payload_len, seq, major=1, minor=0, header_len=16):
    return b"STRK" + struct.pack("<BBBBHHI", major, minor, typ, 0, header_len, payload_len, seq)


def payload(typ):
    if typ == 1:  # TRIGGER: t_send, preset 0
        return struct.pack("<qHHI", 0x1122334455667788, 0, 0, 0)
    if typ == 2:  # RESULT: status ok, joint butt, a measurement
        p = struct.pack("<qqqQqqIBBBB", 1, 2, 3, 1, 50000, 60000, 0, 0, 0, 0, 1)
        p += struct.pack("<9d", 0.0, 0.1, -0.2, 0.01, 0.3, 0.0, 0.0, 0.9, 256.5)
        p += struct.pack("<HHHHHHI", 0, 112, 512, 32, 0, 0, 0)
        return p
    if typ == 3:  # CONFIG: ROI + exposure
        return struct.pack("<IIqHHHHBBHI", 3, 0, 100000, 0, 96, 512, 64, 0, 0, 0, 0)
    if typ == 4:  # CONFIG_ACK: refused, with a reason
        return struct.pack("<QIBBH", 0, 0, 1, 0, 0) + b"roi: x + width = 600 > 512".ljust(48, b"\0")
    if typ == 5:
        return struct.pack("<q", 42)
    if typ == 6:
        p = struct.pack("<qqQ8B", 42, 10**9, 7, 1, 0, 0, 1, 0, 0, 1, 0)
        p += struct.pack("<32Q", *range(32))
        p += struct.pack("<6qII", 1, 2, 3, 4, 5, 6, 100, 0)
        return p
    if typ == 7:
        return struct.pack("<qBBHI", 42, 1, 0, 0, 0)
    if typ == 8:
        p = struct.pack("<qq8B", 42, 7000000, 1, 0, 0, 1, 0, 0, 1, 0)
        p += struct.pack("<8HBBHI", 512, 256, 0, 112, 512, 32, 16, 8, 15, 15, 0, 0)
        p += struct.pack("<qqqII", 10000, 10000000, 100000, 2285, 0) + b"sensor-0001".ljust(32, b"\0")
        return p
    if typ == 9:
        return struct.pack("<5BBH", 2, 0, 1, 1, 0, 0, 0)
    raise ValueError(typ)


def datagram_seeds():
    seeds = {}
    for typ, size in SIZES.items():
        p = payload(typ)
        assert len(p) == size, (typ, len(p))
        seeds[f"type{typ}"] = header(typ, size, 0xFFFFFFF0 + typ) + p
    seeds["major2_trigger"] = header(1, 16, 7, major=2) + payload(1)
    seeds["major2_short"] = header(1, 0, 7, major=2)
    seeds["minor3_longer"] = header(1, 20, 8, minor=3, header_len=20) + b"\0" * 4 + payload(1) + b"\0" * 4
    seeds["result_short_payload"] = header(2, 8, 9) + payload(2)[:8]
    seeds["trailing_bytes"] = header(5, 8, 10) + payload(5) + b"\xAA"
    return seeds


def read(rel):
    with open(os.path.join(ROOT, rel), "rb") as f:
        return f.read()


def first_lines(data, n):
    return b"".join(data.splitlines(keepends=True)[:n])


def yaml_list_cut(data, key, keep):
    """The file with only the first `keep` items of the top-level list `key`."""
    out, items, inside = [], 0, False
    for line in data.splitlines(keepends=True):
        if line.startswith(key + b":"):
            inside = True
            out.append(line)
            continue
        if inside and line.startswith(b"  - "):
            items += 1
        elif inside and line[:1] not in (b" ", b"\n", b""):
            inside = False
        if not inside or items <= keep:
            out.append(line)
    return b"".join(out)


def config_seeds():
    sensor = read("testdata/sensor.yaml")
    daemon = read("firmware/deploy/seamtrackd.yaml").replace(
        b"/usr/share/seamtrack/sensor.yaml", b"sensor.yaml")
    minimal = b"sensor_model: sensor.yaml\nnetwork: {port: 0}\ncamera: {backend: sim}\n"
    scenario = b"""name: butt_example
workpiece: {joint: butt, gap_mm: 0.2, mismatch_mm: 0.1, plate_thickness_mm: 3}
placement: {p_S_mm: [0, 0.5, 1.0], alpha_deg: 5, yaw_deg: 0}
image: {bit_depth: 8, roi: {x: 0, y: 0, width: 512, height: 256}}
stripe: {sigma_px: 1.3, peak_fs: 0.75}
artefacts:
  read_noise: {seed: 1, sigma_fs: 0.008}
  speckle: {seed: 3, contrast: 0.25, grain_px: 2}
  dropouts: {seed: 7, random_count: 1, spans: [{first_column: 100, last_column: 120, factor: 0.1}]}
"""
    v_groove = b"""workpiece: {joint: v_groove, gap_mm: 0.5, opening_angle_deg: 60, depth_mm: 2}
T_S_W: {t_mm: [0, 0, 1], q_wxyz: [1, 0, 0, 0]}
"""
    path = b"""workpiece: {joint: fillet}
path: {T_B_P: {t_mm: [0, 0, 0], q_wxyz: [1, 0, 0, 0]}, pieces: [{length_mm: 50}, {length_mm: 30, radius_mm: 40}]}
"""
    point = read("testdata/calib/point_handeye.yaml")
    board = yaml_list_cut(read("testdata/calib/board_handeye.yaml").replace(
        b"../sensor.yaml", b"sensor.yaml"), b"observations", 2)
    sphere = yaml_list_cut(read("testdata/calib/sphere_handeye.yaml").replace(
        b"../sensor.yaml", b"sensor.yaml"), b"observations", 1)
    views = read("testdata/calib/laser_plane/views.yaml")
    stripe_views = b"""views:
  - T_S_P: {t_mm: [0, -1.75, 0.57], q_wxyz: [0.997, 0.0747, -0.0121, -0.0009]}
    stripe_px: [[10, 120.5], [20, 121.0], [30, 121.4], [40, 121.9], [50, 122.3]]
  - T_S_P: {t_mm: [0, 0.75, 2.48], q_wxyz: [0.9994, -0.0074, -0.0333, 0.0002]}
    stripe_px: [[10, 90.5], [100, 91.0], [200, 91.6], [300, 92.0], [400, 92.7]]
"""
    robot = b"t_ns,lateral_mm\n0,0.0\n1000000,0.01\n2000000,0.03\n3000000,0.02\n"
    sensor_csv = b"t_send_ns,seam_offset_ns,y_mm\n0,150000,0.0\n1000000,150000,-0.01\n2000000,151000,-0.03\n"
    return {
        "sensor_model": {"sensor.yaml": sensor},
        "daemon_config": {"example.yaml": daemon, "minimal.yaml": minimal},
        "render_scenario": {"butt.yaml": scenario, "v_groove.yaml": v_groove, "path.yaml": path},
        "calib_handeye": {"point.yaml": point, "board.yaml": board, "sphere.yaml": sphere},
        "calib_laser_plane": {"images.yaml": views, "stripes.yaml": stripe_views},
        "calib_delay": {"recording.csv": robot + b"\0" + sensor_csv},
    }


def stripe_image(width, height, deep, row, sigma, gap):
    """A Gaussian laser stripe along the columns at `row` (a slight slope),
    missing over the columns `gap` (a butt gap)."""
    full = 65535 if deep else 255
    px = []
    for v in range(height):
        for u in range(width):
            centre = row + 0.002 * u
            val = 0.8 * math.exp(-0.5 * ((v - centre) / sigma) ** 2)
            if gap[0] <= u < gap[1]:
                val = 0.0
            px.append(int(round(0.03 * full + val * full * 0.95)))
    return struct.pack(f"<{len(px)}{'H' if deep else 'B'}", *px)


def pipeline_input(flags, roi, image, window=(0.0, 1.0)):
    return struct.pack("<B4H2d", flags, *roi, *window) + image


def pipeline_seeds():
    seeds = {}
    # 8-bit, 512 x 8 rows, butt (joint 0), gaussian (method 1), at image row 120.
    img8 = stripe_image(512, 8, False, 3.5, 1.3, (250, 254))
    seeds["butt8"] = pipeline_input(0 | (0 << 1) | (1 << 3), (0, 120, 511, 7), img8)
    # The same rows tiled to 32 (the image repeats every 8 rows), lap, steger, with a detail.
    seeds["lap8_tiled"] = pipeline_input(0 | (1 << 1) | (2 << 3) | 0x20, (0, 112, 511, 31), img8)
    # 16-bit, 256 x 6, fillet, centroid, with a seam window.
    img16 = stripe_image(256, 6, True, 2.5, 1.5, (128, 130))
    seeds["fillet16_window"] = pipeline_input(1 | (2 << 1) | (0 << 3) | 0x40, (128, 100, 255, 5),
                                              img16, (0.0, 0.5))
    # An ROI outside the sensor image, passed unchecked.
    seeds["raw_roi"] = pipeline_input(0x80 | (3 << 1), (500, 250, 64, 16), img8[:1024])
    return seeds


def write(target, seeds):
    out = os.path.join(CORPUS, target)
    shutil.rmtree(out, ignore_errors=True)
    os.makedirs(out)
    for name, data in seeds.items():
        with open(os.path.join(out, name), "wb") as f:
            f.write(data)


def main():
    write("datagram", datagram_seeds())
    for target, seeds in config_seeds().items():
        write(target, seeds)
    write("pipeline", pipeline_seeds())


if __name__ == "__main__":
    main()
