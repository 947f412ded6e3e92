# Type stubs of the Rust extension ylm._native; checked against the binary by
# `python -m mypy.stubtest ylm._native` in scripts/test.sh.
from typing import Optional

import numpy as np

__version__: str
MAX_L_MAX: int

def check_l_max(l_max: int) -> int: ...
def index(l: int, m: int) -> int: ...
def lm(i: int) -> tuple[int, int]: ...
def sh_eval_into(
    dirs: np.ndarray,
    l_max: int,
    cs_phase: bool,
    values: np.ndarray,
    grad: Optional[np.ndarray] = None,
    threads: Optional[int] = None,
    fresh: bool = False,
) -> None: ...
def sh_eval_angles_into(
    theta: np.ndarray,
    phi: np.ndarray,
    l_max: int,
    cs_phase: bool,
    values: np.ndarray,
    grad: Optional[np.ndarray] = None,
    threads: Optional[int] = None,
    fresh: bool = False,
) -> None: ...
def plm_column(m: int, l_max: int, theta: np.ndarray) -> np.ndarray: ...
