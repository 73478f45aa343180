"""Segmentation (ntc.segment, ntc.downsample): sizes, NaN, empty and odd data."""

from __future__ import annotations

import numpy as np

from _harness import case

from ._common import InputError, ball_volume, ntc


def _vol():
    return ball_volume(16, 5.0)


@case("segmentation", raises=(InputError, r"sigma"))
def sigma_huge():
    ntc.segment(_vol(), sigma=1e9)


@case("segmentation", raises=(InputError, r"sigma"))
def sigma_negative():
    ntc.segment(_vol(), sigma=-1.0)


@case("segmentation", raises=(InputError, r"sigma"))
def sigma_nan():
    ntc.segment(_vol(), sigma=float("nan"))


@case("segmentation", raises=(InputError, r"sigma"))
def sigma_string():
    ntc.segment(_vol(), sigma="big")


@case("segmentation", raises=(InputError, r"closing"))
def closing_larger_than_volume():
    ntc.segment(_vol(), closing=1e6)


@case("segmentation", raises=(InputError, r"opening"))
def opening_larger_than_volume():
    ntc.segment(_vol(), opening=1e6)


@case("segmentation", raises=(InputError, r"opening"))
def opening_negative():
    ntc.segment(_vol(), opening=-2.0)


@case("segmentation", raises=(InputError, r"closing"))
def closing_negative():
    ntc.segment(_vol(), closing=-2.0)


@case("segmentation", raises=(InputError, r"closing"))
def closing_nan():
    ntc.segment(_vol(), closing=float("nan"))


@case("segmentation", raises=(InputError, r"(volume|data|array).*(empty|size 0|zero)"))
def empty_volume():
    ntc.segment(np.zeros((1, 0, 8, 8), np.float32))


@case("segmentation", raises=(InputError, r"(volume|data).*(complex)"))
def complex_volume():
    ntc.segment(_vol().astype(np.complex64))


@case("segmentation", raises=(InputError, r"(volume|data).*(NaN|non-finite|finite)"))
def nan_volume():
    v = _vol()
    v[:] = np.nan
    ntc.segment(v)


@case("segmentation", raises=(InputError, r"volume: 16 NaN value.*nan_to_num"))
def partly_nan_volume():
    v = _vol()
    v[0, 0, 0, :] = np.nan
    ntc.segment(v)


@case("segmentation", raises=(InputError, r"(volume|data|constant|threshold)"))
def constant_volume():
    ntc.segment(np.ones((1, 8, 8, 8), np.float32))


@case("segmentation", raises=(InputError, r"channel"))
def channel_out_of_range():
    ntc.segment(_vol(), channel=3)


@case("segmentation", raises=(InputError, r"channel"))
def channel_negative():
    ntc.segment(_vol(), channel=-5)


@case("segmentation", raises=(InputError, r"(volume|data|channel)"))
def zero_channels():
    ntc.segment(np.zeros((0, 8, 8, 8), np.float32))


@case("segmentation", raises=(InputError, r"threshold"))
def threshold_unknown_name():
    ntc.segment(_vol(), threshold="bogus")


@case("segmentation", raises=(InputError, r"threshold"))
def threshold_nan():
    ntc.segment(_vol(), threshold=float("nan"))


@case("segmentation", raises=(InputError, r"threshold"))
def threshold_above_max():
    ntc.segment(_vol(), threshold=10.0)


@case("segmentation", raises=(InputError, r"inside"))
def inside_unknown():
    ntc.segment(_vol(), inside="sideways")


@case("segmentation", raises=(InputError, r"method"))
def method_unknown():
    ntc.segment(_vol(), method="magic")


@case("segmentation", raises=(InputError, r"iterations"))
def iterations_negative():
    ntc.segment(_vol(), method="chan_vese", iterations=-1)


@case("segmentation", raises=(InputError, r"iterations"))
def iterations_huge():
    ntc.segment(_vol(), method="chan_vese", iterations=10**9)


@case("segmentation", raises=(InputError, r"downsample"))
def downsample_zero():
    ntc.segment(_vol(), downsample=0)


@case("segmentation", raises=(InputError, r"downsample"))
def downsample_larger_than_volume():
    ntc.segment(_vol(), downsample=1000)


@case("segmentation", raises=(InputError, r"spacing"))
def spacing_string():
    ntc.segment(_vol(), spacing="1 1 1")


@case("segmentation", raises=(InputError, r"spacing"))
def spacing_zero():
    ntc.segment(_vol(), spacing=(0, 1, 1))


@case("segmentation", raises=(InputError, r"(volume|data).*(shape|dimension)"))
def two_d_array():
    ntc.segment(np.zeros((8, 8), np.float32))


@case("segmentation", raises=(InputError, r"(volume|data)"))
def string_volume():
    ntc.segment("not a volume")


@case("segmentation", ok=True)
def bool_volume_accepted():
    m = ntc.segment(_vol() > 0.5, threshold=0.5)
    assert m.dtype == bool and m.sum() > 100


@case("segmentation", raises=(InputError, r"factor"))
def downsample_fn_zero():
    ntc.downsample(_vol(), 0)


@case("segmentation", raises=(InputError, r"factor"))
def downsample_fn_negative():
    ntc.downsample(_vol(), -2)


@case("segmentation", raises=(InputError, r"factor"))
def downsample_fn_huge():
    ntc.downsample(_vol(), 10**6)


@case("segmentation", raises=(InputError, r"factor"))
def downsample_fn_nan():
    ntc.downsample(_vol(), float("nan"))


@case("segmentation", raises=(InputError, r"(volume|data)"))
def downsample_fn_empty():
    ntc.downsample(np.zeros((1, 0, 4, 4), np.float32), 2)
