"""The compiled projection kernels (_ckernels.c through _kernels.py) against their numpy
references: triangle soups with degenerate faces and pixels exactly on edges, every volume
dtype, non-contiguous and non-native arrays, samples outside the volume, threads against one
thread, and a fresh process that projects without loading numba (no JIT)."""

import subprocess
import sys

import numpy as np
import pytest

from napari_tissue_cartography import _kernels as K


@pytest.fixture
def rng():
    return np.random.default_rng(7)


def soup(rng, nf, k=6, snap=None):
    """Random UV triangles (some degenerate, some without UV) with random corner values."""
    cuv = rng.random((nf, 3, 2))
    if snap:  # corners on a coarse lattice that the grid's pixels hit exactly: pixels on edges
        cuv = np.round(cuv * snap) / snap
    cuv[:4, 2] = cuv[:4, 1]  # zero area
    cuv[4:6, :, 0] = 0.25  # collinear, zero width
    ok = rng.random(nf) > 0.1
    return cuv, rng.normal(size=(nf, 3, k)), ok


@pytest.mark.parametrize("grid, snap", [("center", None), ("btc", 8), ("btc", None)])
@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_rasterize_matches_reference_on_a_triangle_soup(rng, grid, snap, dtype):
    h, w = 65, 49  # btc grid: pixel j at u = j / 48, so the 1/8 lattice lies on pixels
    cuv, cv, ok = soup(rng, 300, snap=snap)
    au, bu, av, bv = K.grid_affine(h, w, grid)
    out = np.empty((6, h, w), dtype)
    fid = np.empty((h, w), np.int32)
    n_overlap = K.rasterize_kernel(cuv, cv, ok, au, bu, av, bv, out, fid, 3)
    ref, ref_id = K.rasterize_reference(cuv, cv, ok, h, w, grid, renormalize=3)
    np.testing.assert_array_equal(fid, ref_id)
    assert (fid >= 0).mean() > 0.8 and not np.isin(fid, np.flatnonzero(~ok)).any()
    assert n_overlap > 100  # 300 random triangles overlap a lot
    np.testing.assert_array_equal(np.isnan(out), fid[None].repeat(6, 0) < 0)
    tol = 1e-9 if dtype == np.float64 else 2e-6
    np.testing.assert_allclose(out, ref, rtol=tol, atol=tol * 4, equal_nan=True)
    np.testing.assert_allclose(np.linalg.norm(out[3:].astype(np.float64), axis=0)[fid >= 0], 1, atol=tol * 4)


def test_rasterize_threads_and_non_contiguous_arguments(rng):
    h, w = 90, 70
    cuv, cv, ok = soup(rng, 500, k=4)
    au, bu, av, bv = K.grid_affine(h, w, "center")
    res = []
    for par in (False, True):
        out, fid = np.empty((4, h, w)), np.empty((h, w), np.int32)
        n = K.rasterize_kernel(cuv, cv, ok, au, bu, av, bv, out, fid, -1, parallel=par)
        res.append((out, fid, n))
    np.testing.assert_array_equal(res[0][0], res[1][0])
    np.testing.assert_array_equal(res[0][1], res[1][1])
    assert res[0][2] == res[1][2] > 0
    # Fortran-ordered inputs, a strided output and an int64 face_id: converted at the boundary
    big = np.full((4, h, 2 * w), 7.0)
    fid64 = np.empty((h, w), np.int64)
    n = K.rasterize_kernel(np.asfortranarray(cuv), np.asfortranarray(cv), ok.astype(np.uint8), au, bu, av, bv,
                           big[:, :, ::2], fid64, -1)
    assert n == res[0][2]
    np.testing.assert_array_equal(big[:, :, ::2], res[0][0])
    assert np.all(big[:, :, 1::2] == 7.0)
    np.testing.assert_array_equal(fid64, res[0][1])


def test_boundary_band_matches_reference(rng):
    h, w = 60, 80
    cuv, cv, ok = soup(rng, 20, k=3)
    au, bu, av, bv = K.grid_affine(h, w, "btc")
    out, fid = np.empty((3, h, w)), np.empty((h, w), np.int32)
    K.rasterize_kernel(cuv, cv, ok, au, bu, av, bv, out, fid, -1)
    edge_uv = rng.random((40, 2, 2))
    edge_uv[0, 1] = edge_uv[0, 0]  # a zero-length edge: its end point
    edge_values = rng.normal(size=(40, 2, 3))
    ref = out.copy()
    best = np.full((h, w), np.inf)
    n = K.boundary_band_kernel(edge_uv, edge_values, au, bu, av, bv, 4e-4, out, fid, best)
    K.boundary_band_reference(edge_uv, edge_values, h, w, "btc", 4e-4, ref, fid)
    filled = np.isfinite(best)
    assert n == filled.sum() > 200 and not (filled & (fid >= 0)).any()
    assert np.all(best[filled] <= 4e-4)
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12, equal_nan=True)


def nearest_reference(vol, positions, normals, offsets, spacing):
    """order=0: the voxel nearest to each sample point (round half up), NaN outside."""
    p = np.asarray(positions, np.float64)
    n = np.asarray(normals, np.float64)
    n = n / np.linalg.norm(n, axis=0)
    shape = np.asarray(vol.shape)[:, None, None]
    res = []
    for o in offsets:
        q = (p + o * n) / np.asarray(spacing, np.float64)[:, None, None]
        inside = np.all((q >= 0) & (q <= shape - 1), axis=0)
        idx = np.where(inside, np.floor(q + 0.5), 0).astype(np.int64)
        res.append(np.where(inside, vol[idx[0], idx[1], idx[2]].astype(np.float64), np.nan))
    return np.stack(res)


def sample_points(rng, shape, spacing, h=30, w=40):
    ext = (np.array(shape) - 1) * spacing
    pos = rng.uniform(-0.15 * ext - 1, 1.15 * ext + 1, size=(h, w, 3)).transpose(2, 0, 1).copy()
    pos[:, 0, :2] = np.array([[0, 0, 0], ext]).T  # the volume's first and last voxel
    pos[:, 1, :4] = np.nan  # outside the layout
    nrm = rng.normal(size=(3, h, w)) * 2.5
    return pos, nrm


VOLUME_DTYPES = ["uint8", "uint16", "int8", "int16", "int32", "uint32", "int64", "uint64", "float32", "float64",
                 ">u2", "<f4", "float16", "bool"]


@pytest.mark.parametrize("dtype", VOLUME_DTYPES)
def test_sample_every_volume_dtype_against_references(rng, dtype):
    shape, sp = (7, 9, 11), np.array([1.5, 0.75, 1.0])
    vol = (rng.random(shape) * (1 if dtype == "bool" else 120)).astype(dtype)
    if dtype == "bool":
        vol = rng.random(shape) > 0.5
    pos, nrm = sample_points(rng, shape, sp)
    offs = np.array([-1.0, 0.0, 2.5])
    ref1 = K.sample_reference(vol.astype(np.float64), pos, nrm, offs, sp)
    ref0 = nearest_reference(vol, pos, nrm, offs, sp)
    for order, ref in ((1, ref1), (0, ref0)):
        out = np.empty((3, 30, 40), np.float32)
        K.sample_kernel(vol, pos.astype(np.float32), nrm.astype(np.float32), offs, sp, order, out)
        out64 = np.empty((3, 30, 40))
        K.sample_kernel(vol, pos, nrm, offs, sp, order, out64)
        inside = np.isfinite(ref)
        assert 0.15 < inside.mean() < 0.9  # samples inside and outside the volume
        np.testing.assert_array_equal(np.isfinite(out64), inside)
        np.testing.assert_allclose(out64, ref, rtol=1e-12, atol=1e-9, equal_nan=True)
        # float32 positions: the same points up to float32 rounding
        close = np.isfinite(out) & inside
        assert close.mean() > 0.95 * inside.mean()
        np.testing.assert_allclose(out[close], ref[close], atol=1e-3 * 120)
    np.testing.assert_allclose(out64[1, 0, :2], vol.astype(np.float64)[[0, -1], [0, -1], [0, -1]])


def test_sample_thin_axes_and_non_contiguous_arrays(rng):
    sp = np.ones(3)
    for shape in [(1, 8, 9), (6, 1, 9), (6, 8, 1), (2, 2, 2)]:
        vol = rng.random(shape)
        pos, nrm = sample_points(rng, shape, sp, 20, 20)
        out = np.empty((2, 20, 20))
        K.sample_kernel(vol, pos, nrm, np.array([0.0, 0.3]), sp, 1, out)
        ref = K.sample_reference(vol, pos, nrm, [0.0, 0.3], sp)
        np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12, equal_nan=True)
    big = rng.random((12, 9, 22))
    vol = big[::2, :, 1::2]  # strided
    pos, nrm = sample_points(rng, vol.shape, sp)
    out = np.full((3, 30, 80), -5.0, np.float32)
    K.sample_kernel(vol, np.asfortranarray(pos), nrm[:, :, ::-1], np.array([-1.0, 0.0, 1.0]), sp, 1,
                    out[:, :, ::2])
    ref = K.sample_reference(np.ascontiguousarray(vol), pos, nrm[:, :, ::-1], [-1.0, 0.0, 1.0], sp)
    np.testing.assert_allclose(out[:, :, ::2], ref, rtol=1e-6, atol=1e-6, equal_nan=True)
    assert np.all(out[:, :, 1::2] == -5.0)


@pytest.mark.parametrize("order", [0, 1])
def test_sample_threads_agree_with_one_thread(rng, order):
    vol = (rng.random((20, 30, 25)) * 4000).astype(np.uint16)
    pos, nrm = sample_points(rng, vol.shape, np.ones(3), 130, 50)
    res = []
    for par in (False, True):
        out = np.empty((4, 130, 50), np.float32)
        K.sample_kernel(vol, pos, nrm, np.array([-2.0, -1.0, 1.0, 2.0]), np.ones(3), order, out, parallel=par)
        res.append(out)
    np.testing.assert_array_equal(res[0], res[1])
    assert np.isfinite(res[0]).sum() > 5000


def test_a_fresh_process_projects_without_numba():
    """The projection runs on the compiled kernels: no numba import, no JIT in a new process."""
    code = (
        "import sys, numpy as np, napari_tissue_cartography as ntc\n"
        "v, f = np.array([[0, 0, 0], [0, 9, 0], [0, 0, 9.]]), np.array([[0, 1, 2]])\n"
        "m = ntc.Mesh(v, f, uv=np.array([[0, 0], [1, 0], [0, 1.]]), uv_faces=f)\n"
        "p = ntc.project(np.ones((3, 12, 12), np.uint16), m, 32, [0.0])\n"
        "assert np.nanmax(p.data) == 1, p.data\n"
        "print('numba' in sys.modules)\n"
    )
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "False"


@pytest.mark.skipif(not hasattr(__import__("os"), "fork"), reason="needs fork")
def test_threads_work_in_a_forked_child(rng):
    """The bad-input corpus and batch workers fork a warmed parent: the pool starts afresh."""
    import os

    vol = rng.random((8, 9, 10))
    pos, nrm = sample_points(rng, vol.shape, np.ones(3), 64, 20)
    ref = np.empty((1, 64, 20))
    K.sample_kernel(vol, pos, nrm, np.array([0.5]), np.ones(3), 1, ref, parallel=True)  # pool started
    r, w = os.pipe()
    pid = os.fork()
    if pid == 0:  # child: same call on the threads, then report
        try:
            out = np.empty((1, 64, 20))
            K.sample_kernel(vol, pos, nrm, np.array([0.5]), np.ones(3), 1, out, parallel=True)
            os.write(w, b"1" if np.array_equal(out, ref, equal_nan=True) else b"0")
        finally:
            os._exit(0)
    os.close(w)
    import select

    ready, _, _ = select.select([r], [], [], 60)
    got = os.read(r, 1) if ready else b"timeout"
    if not ready:  # the child waits on threads it does not have
        os.kill(pid, 9)
    os.waitpid(pid, 0)
    assert got == b"1"
