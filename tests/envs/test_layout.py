import torch

from uniexo.envs import layout as L


def test_group_sizes_match_the_paper():
    assert L.group_size("proprio") == 471
    assert L.group_size("reference") == 886
    assert L.group_size("scan") == 117
    assert L.ACTOR_OBS_SIZE == 1474


def test_term_slices_tile_the_actor_observation_in_group_order():
    s = L.term_slices()
    stops = sorted((v.start, v.stop) for v in s.values())
    assert stops[0][0] == 0 and stops[-1][1] == L.ACTOR_OBS_SIZE
    assert all(a[1] == b[0] for a, b in zip(stops, stops[1:]))
    assert s["foot_contacts"].start == 0
    assert s["tracking_error"].start == 471
    assert s["height_scan"] == slice(1357, 1474)


def test_split_observation_gives_encoder_and_decoder_parts():
    obs = torch.arange(3 * L.ACTOR_OBS_SIZE, dtype=torch.float32).reshape(3, -1)
    ref, prop, scan = L.split_observation(obs)
    assert ref.shape == (3, 886) and prop.shape == (3, 471) and scan.shape == (3, 117)
    assert float(prop[0, 0]) == 0.0 and float(ref[0, 0]) == 471.0 and float(scan[0, -1]) == L.ACTOR_OBS_SIZE - 1
