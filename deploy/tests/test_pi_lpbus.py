import numpy as np

from uniexo_pi.lpbus import GET_SENSOR_DATA, LpBusParser, checksum, decode_sensor_data, encode_frame, encode_sensor_data


def test_frame_layout():
    f = encode_frame(0x0102, 0x0009, b"\x10\x20")
    assert f[0] == 0x3A and f[-2:] == b"\r\n"
    assert f[1:3] == b"\x02\x01" and f[3:5] == b"\x09\x00" and f[5:7] == b"\x02\x00"
    assert (
        int.from_bytes(f[9:11], "little")
        == (0x02 + 0x01 + 0x09 + 0x02 + 0x10 + 0x20)
        == checksum(0x0102, 9, b"\x10\x20")
    )


def test_stream_split_merged_garbage_and_corruption():
    q = np.array([0.9, 0.1, -0.2, 0.3])
    frames = [encode_frame(3, GET_SENSOR_DATA, encode_sensor_data(k, np.array([k, 2.0, 3.0]), q)) for k in range(6)]
    bad = bytearray(frames[2])
    bad[12] ^= 0x55
    stream = b"\x00\x3a\xff" + frames[0] + frames[1] + bytes(bad) + frames[3] + b"noise" + frames[4] + frames[5]
    p = LpBusParser()
    got = []
    for i in range(0, len(stream), 7):  # odd chunk size splits every frame
        got += p.feed(stream[i : i + 7])
    stamps = [decode_sensor_data(f.data).timestamp_counts for f in got]
    assert stamps == [0, 1, 3, 4, 5]
    assert p.bad_checksum >= 1 and p.frames_ok == 5
    d = decode_sensor_data(got[-1].data)
    np.testing.assert_allclose(d.quat, q, atol=1e-7)
    np.testing.assert_allclose(d.gyro, [5.0, 2.0, 3.0])
