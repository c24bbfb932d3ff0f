"""Scenes: presets give the paper's numbers, TOML round-trips, bad input is refused naming the field."""

import math

import pytest

import dem


def test_paper_preset_caption_values():
    s = dem.Scene.paper(2.0)
    # k_n = 898.26 N/m, gamma_n = 3.544e-3 kg/s for d_s = 0.6 mm, rho = 2400 kg/m^3, g = 9.8
    m_s = 2400 * math.pi / 6 * 0.6e-3 ** 3
    assert s.contact.k_n * m_s * 9.8 / 0.6e-3 == pytest.approx(898.26, rel=1e-4)
    assert s.contact.gamma_n * m_s / math.sqrt(0.6e-3 / 9.8) == pytest.approx(3.5441e-3, rel=1e-4)
    assert s.dt == pytest.approx(0.005 / 50)
    assert s.particles.n_large == 625 and s.contact.mu == 0.5
    assert s.box.length == pytest.approx(83.3333, rel=1e-5) and s.box.width == 5 and s.box.inclination == 25


def test_paper_as_run_values():
    s = dem.Scene.paper_as_run(2.0)
    assert s.contact.k_n == pytest.approx(6542, rel=1e-3)
    assert s.contact.gamma_n == pytest.approx(33.7, rel=2e-3)
    assert s.contact.t_c == pytest.approx(0.0287, rel=2e-3)
    assert s.contact.r_c == pytest.approx(0.38, abs=5e-3)
    assert s.contact.mu == 0.8 and s.contact.k_t == pytest.approx(2 / 7 * s.contact.k_n)


def test_toml_round_trip(tmp_path):
    s = dem.Scene.paper_as_run(1.5).replace(contact={"model": "tangential-dissipation"}, seed=9)
    p = tmp_path / "s.toml"
    s.to_toml(p)
    assert dem.Scene.from_toml(p) == s


def test_profile_start_round_trips_and_other_scenes_keep_their_toml(tmp_path):
    s = dem.Scene.tiny().replace(start={"kind": "profile", "peclet": 6.5})
    p = tmp_path / "s.toml"
    s.to_toml(p)
    assert dem.Scene.from_toml(p) == s and "peclet = 6.5" in p.read_text()
    # left out when None: scenes without it keep the TOML (and run keys) they had
    assert "peclet" not in dem.Scene.tiny().to_toml_string()


@pytest.mark.parametrize("text, field", [
    ("[contact]\nmu = -0.1\n", "contact.mu"),
    ("[contact]\nmodel = 'hertz'\n", "contact.model"),
    ("[box]\nheight = 3\n", "box.height"),
    ("colour = 3\n", "colour"),
    ("[particles]\nn_small = 2.5\n", "particles.n_small"),
    ("[particles]\nsize_ratio = 0.5\n", "particles.size_ratio"),
    ("[time]\ndt_over_tc = 0\n", "time.dt_over_tc"),
    ("[box]\nwidth = 3.0\n", "box.width"),
    ("[start]\nkind = 'tidy'\n", "start.kind"),
    ("[box]\ninclination = 'steep'\n", "box.inclination"),
    ("[start]\nkind = 'profile'\n", "start.peclet"),
    ("[start]\nkind = 'profile'\npeclet = -1.0\n", "start.peclet"),
    ("[start]\nkind = 'mixed'\npeclet = 5.0\n", "start.peclet"),
])
def test_bad_scenes_are_refused_naming_the_field(text, field):
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        dem.Scene.from_toml_string(text)


def test_dt_too_large_raises_named_error():
    scene = dem.Scene.tiny(n_small=60, t_end=1.0).replace(time={"dt_over_tc": 0.9})
    with pytest.warns(UserWarning, match=r"coarser than t_c / 10"):   # the silent zone below instability
        sim = dem.Simulation(scene)
    with pytest.raises(dem.TimeStepTooLarge, match=r"safe dt"):
        sim.step(3000)
