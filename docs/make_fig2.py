"""Write ``docs/fig2_perceptibility_vs_pose.png``, the reproduction of the paper's Fig. 2 (:mod:`pgv.evaluation.fig2`).

Run from the checkout: ``.venv/bin/python docs/make_fig2.py``.
"""

from pathlib import Path

from pgv.evaluation.fig2 import plot_fig2

if __name__ == "__main__":
    print(plot_fig2(Path(__file__).with_name("fig2_perceptibility_vs_pose.png")))
