"""Plots leave a library user's matplotlib alone: no backend switch, no pyplot figures."""

from __future__ import annotations

import matplotlib
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from auvtune.plots import convergence_png, response_png


def test_plots_keep_the_users_backend_and_figures(tmp_path):
    before = matplotlib.get_backend()
    matplotlib.use("svg")  # a user's choice that is not Agg, which the plots used to force
    try:
        user_figure = plt.figure()
        log = pd.DataFrame({"generation": [0, 1, 2], "best": [3.0, 2.0, 1.0],
                            "mean": [4.0, 3.0, 2.5]})
        convergence_png(log, tmp_path / "convergence.png", "title", "ITAE")
        time = np.linspace(0.0, 10.0, 101)
        response = pd.DataFrame({"time_s": time, "scenario": "step", "source": "ga",
                                 "reference": 1.0, "output": 1 - np.exp(-time)})
        response_png(response, tmp_path / "response.png", "title", "u [m/s]")
        assert matplotlib.get_backend() == "svg"
        assert plt.get_fignums() == [user_figure.number]
        for name in ("convergence.png", "response.png"):
            assert (tmp_path / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    finally:
        plt.close("all")
        matplotlib.use(before)
