"""Atomic writes: a failure at any moment leaves the old file and no debris."""

import os

import pytest

from pursuit_common.atomic import atomic_savefig, atomic_write, atomic_write_text


def test_failed_write_keeps_the_old_file(tmp_path):
    path = tmp_path / "metrics.csv"
    atomic_write_text(path, "old\n")

    def half_then_die(f):
        f.write("new, but only ha")
        raise KeyboardInterrupt  # a kill in the middle of the write

    with pytest.raises(KeyboardInterrupt):
        atomic_write(path, "w", half_then_die)
    assert path.read_text() == "old\n"
    assert os.listdir(tmp_path) == ["metrics.csv"]


def test_savefig_writes_a_png(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [1, 0])
    atomic_savefig(fig, tmp_path / "reward.png", dpi=50)
    plt.close(fig)
    assert (tmp_path / "reward.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert os.listdir(tmp_path) == ["reward.png"]
