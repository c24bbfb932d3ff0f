"""A LAMMPS text dump and our snapshot of the same particles give the same profiles."""

import math

import numpy as np
import pytest

from dem.lammps_dump import read_lammps_dump, read_lammps_run
from dem.profiles import profiles, profiles_from_snapshots
from dem.snapshots import Snapshot, write_snapshot

D_S, G, DT = 0.6e-3, 9.8, 7.824607964359516e-07


def make_snapshot(seed=0, t=0.0, step=0):
    rng = np.random.default_rng(seed)
    n_base, n_flow = 60, 240
    L, W = 10.0, 5.0
    base = np.column_stack([rng.uniform(0, L, n_base), rng.uniform(0, W, n_base), np.zeros(n_base)])
    flow = np.column_stack([rng.uniform(0, L, n_flow), rng.uniform(0, W, n_flow), rng.uniform(1, 12, n_flow)])
    species = np.r_[np.where(rng.random(n_flow) < 0.6, 0, 1), np.full(n_base, 2)].astype(np.int8)
    pos = np.r_[flow, base]
    d = np.where(species == 1, 2.0, 1.0)
    vel = rng.normal(0, 0.3, (pos.shape[0], 3)) * (species != 2)[:, None]
    vel[:, 0] += 1.5 * (species != 2)
    return Snapshot(t=t, step=step, positions=pos, velocities=vel, angular_velocities=np.zeros_like(pos),
                    diameters=d, species=species, box_length=L, box_width=W, inclination=25.0,
                    wall_z=-0.25, contact_i=np.zeros(0, np.int64), contact_j=np.zeros(0, np.int64),
                    contact_force=np.zeros((0, 3)), contact_branch=np.zeros((0, 3)))


def write_dump(path, snaps, shuffle=True):
    """What ``write_dump all custom ... id type diameter x y z vx vy vz`` writes (SI units)."""
    rng = np.random.default_rng(1)
    vunit = math.sqrt(G * D_S)
    with open(path, "w") as f:
        for s in snaps:
            n = s.n
            order = rng.permutation(n) if shuffle else np.arange(n)
            types = np.array([1, 2, 3])[s.species]
            f.write(f"ITEM: TIMESTEP\n{s.step}\nITEM: NUMBER OF ATOMS\n{n}\n")
            f.write("ITEM: BOX BOUNDS pp pp mm\n")
            f.write(f"0 {s.box_length * D_S:.9g}\n0 {s.box_width * D_S:.9g}\n-0.00015 0.012\n")
            f.write("ITEM: ATOMS id type diameter x y z vx vy vz\n")
            for k in order:
                x = s.positions[k] * D_S
                v = s.velocities[k] * vunit
                f.write(f"{k + 1} {types[k]} {s.diameters[k] * D_S:.9g} {x[0]:.9g} {x[1]:.9g} {x[2]:.9g} "
                        f"{v[0]:.9g} {v[1]:.9g} {v[2]:.9g}\n")


def test_lammps_dump_and_snapshot_give_the_same_profiles(tmp_path):
    steps = [0, 12780]
    tunit = math.sqrt(D_S / G)
    snaps = [make_snapshot(k, t=st * DT / tunit, step=st) for k, st in enumerate(steps)]
    write_dump(tmp_path / "r2.dump.multi", snaps)
    back = read_lammps_dump(tmp_path / "r2.dump.multi", length=D_S, g=G, dt=DT, wall_z=-0.25)
    assert [b.step for b in back] == steps
    for a, b in zip(snaps, back):
        assert b.t == pytest.approx(a.t, rel=1e-12)
        assert np.array_equal(a.species, b.species)
        assert np.allclose(a.positions, b.positions, atol=1e-7)
        assert np.allclose(a.velocities, b.velocities, atol=1e-7)
    z = np.arange(-2.0, 16.0, 0.1)
    ours = profiles_from_snapshots(snaps, z=z, stress="weight")
    theirs = profiles_from_snapshots(back, z=z, stress="weight")
    for name in ("volume_small", "volume_large", "volume", "volume_fixed", "phi", "density",
                 "stress_zz", "velocity_x", "temperature", "com_small", "com_large"):
        assert np.allclose(ours[name], theirs[name], rtol=1e-6, atol=1e-9, equal_nan=True), name


def test_run_directories_of_both_kinds_give_the_same_profiles(tmp_path):
    tunit = math.sqrt(D_S / G)
    snaps = [make_snapshot(k, t=k * 1000 * DT / tunit, step=1000 * k) for k in range(3)]
    ours_dir = tmp_path / "ours"
    for k, s in enumerate(snaps):
        write_snapshot(str(ours_dir / "snapshots" / f"snap_{k:06d}.h5"), s)
    lmp_dir = tmp_path / "lammps"
    lmp_dir.mkdir()
    for k, s in enumerate(snaps):  # one file per frame, as ``dump ... out.dump.*`` writes
        write_dump(lmp_dir / f"r2.dump.{s.step}", [s])
    (lmp_dir / "r2.json").write_text(f'{{"d_s": {D_S}, "g": {G}, "dt": {DT}, "angle_deg": 25.0}}')
    a = profiles(ours_dir, stress="weight")
    b = profiles(lmp_dir)
    assert (ours_dir / "profiles.nc").exists() and (lmp_dir / "profiles.nc").exists()
    assert b.attrs["source"] == "lammps" and b.attrs["stress_source"] == "weight"
    assert np.allclose(a.t, b.t)
    assert np.allclose(a.phi.sel(z=slice(1, 11)), b.phi.sel(z=slice(1, 11)), rtol=1e-6)
    assert np.allclose(a.stress_zz, b.stress_zz, rtol=1e-6, atol=1e-9)
    again = profiles(lmp_dir)  # reuses profiles.nc
    assert np.allclose(again.phi.sel(z=slice(1, 11)), b.phi.sel(z=slice(1, 11)))


def test_glob_and_bad_dumps(tmp_path):
    s = make_snapshot()
    write_dump(tmp_path / "a.dump.0", [s])
    write_dump(tmp_path / "a.dump.10", [make_snapshot(1, step=10)])
    frames = read_lammps_run(str(tmp_path / "a.dump.*"), length=D_S, g=G)
    assert [f.step for f in frames] == [0, 10]
    bad = tmp_path / "bad.txt"
    bad.write_text("ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n5\nITEM: BOX BOUNDS pp pp mm\n0 1\n0 1\n0 1\n"
                   "ITEM: ATOMS id type x y z\n1 1 0 0 0\n")
    with pytest.raises(ValueError, match="truncated"):
        read_lammps_dump(bad)
    with pytest.raises(ValueError, match="no file matches"):
        read_lammps_run(str(tmp_path / "nothing.*"))
    with pytest.raises(ValueError, match="length"):
        read_lammps_dump(tmp_path / "a.dump.0", length=-1.0)
    with pytest.raises(ValueError, match="not a directory"):
        profiles(tmp_path / "missing")


def test_a_run_that_went_on_is_extended_not_recomputed(tmp_path, monkeypatch):
    snaps = [make_snapshot(k % 2, t=float(k), step=k) for k in range(4)]  # within one grid
    d = tmp_path / "run"
    for k, s in enumerate(snaps[:2]):
        write_snapshot(str(d / "snapshots" / f"snap_{k:06d}.h5"), s)
    first = profiles(d, stress="weight")
    for k, s in enumerate(snaps[2:], start=2):
        write_snapshot(str(d / "snapshots" / f"snap_{k:06d}.h5"), s)
    import dem.snapshots

    read = []
    real = dem.snapshots.read_snapshot
    monkeypatch.setattr(dem.snapshots, "read_snapshot", lambda path: read.append(path) or real(path))
    grown = profiles(d, stress="weight")
    assert len(read) == 2   # only the new snapshots are read
    fresh = profiles_from_snapshots(snaps, z=first.z.values, stress="weight")
    assert grown.sizes["t"] == 4 and np.array_equal(grown.z, first.z)
    assert np.allclose(grown.phi, fresh.phi, equal_nan=True)
    assert np.allclose(grown.stress_zz, fresh.stress_zz)
