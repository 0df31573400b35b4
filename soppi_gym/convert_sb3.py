"""``python -m soppi_gym.convert_sb3 MODEL.zip OUT [--vecnormalize PKL] [--algo ALGO]``: convert a *trusted*
Stable-Baselines3 model (and its ``VecNormalize`` statistics) into the pickle-free export folder ``OUT``
(``policy.json``, ``policy.pt``, ``vecnormalize.npz``) that :meth:`soppi_gym.SB3Agent.load`, ``reference=`` and
``train_dynamics policy=`` read without ``trust_pickle``.

Loading the SB3 files unpickles them, so a crafted file runs code: convert only files you made or trust.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from soppi_gym.agents.sb3 import convert_sb3_model
from soppi_gym.agents.sb3_files import POLICY_FILE, SB3_ALGORITHMS, STATISTICS_FILE, WEIGHTS_FILE

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> Path:
    """Parse ``argv`` (None: the command line), convert, print the files written; returns the folder."""
    parser = argparse.ArgumentParser(
        prog="python -m soppi_gym.convert_sb3",
        description="Convert a trusted SB3 model .zip (this unpickles it: a crafted file runs code) into "
                    "soppi_gym's pickle-free format.")
    parser.add_argument("model", help="the SB3 model .zip")
    parser.add_argument("out", help=f"the export folder ({POLICY_FILE}, {WEIGHTS_FILE}, {STATISTICS_FILE})")
    parser.add_argument("--vecnormalize", default=None,
                        help="SB3's VecNormalize statistics .pkl (default: <model>_vecnormalize.pkl if it exists)")
    parser.add_argument("--algo", default=None, choices=SB3_ALGORITHMS, help="default: read from the zip")
    arguments = parser.parse_args(argv)
    out = convert_sb3_model(arguments.model, arguments.out, arguments.vecnormalize, arguments.algo)
    written = [out / POLICY_FILE, out / WEIGHTS_FILE] + ([out / STATISTICS_FILE] if (out / STATISTICS_FILE).is_file()
                                                         else [])
    print("wrote " + ", ".join(str(path) for path in written))
    return out


if __name__ == "__main__":
    main()
