"""telelocomotion: human whole-body dynamic telelocomotion of bipedal robots.

Implements Colin, Sim and Ramos, "Bipedal Robot Walking Control Using Human Whole-Body Dynamic
Telelocomotion" (ICRA 2023). The laws live in small pure modules, imported downward only:

- :mod:`telelocomotion.params`: body parameters (Table ``paramtable``);
- :mod:`telelocomotion.lipm`: the LIP (``LIPeqmain`` .. ``orbitalslopeeq``);
- :mod:`telelocomotion.similarity`: dynamic similarity (``dynsimkinconst``, ``dynsimdynconst``);
- :mod:`telelocomotion.reference`: the human walking reference (``endofstepdcm_walkingref`` ..
  ``DCMtrajclosedform``);
- :mod:`telelocomotion.bilateral`: DBFT (``robotfeedforward`` .. ``virtualspringeq``, frontal);
- :mod:`telelocomotion.step_placement`: ``steplengtheq``, ``steplengtheqfinal``;
- :mod:`telelocomotion.hlip`: H-LIP step-to-step dynamics.
"""

from importlib.metadata import PackageNotFoundError, version

from telelocomotion.params import HUMAN, TELLO, Body

try:
    __version__ = version("telelocomotion")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

__all__ = ["HUMAN", "TELLO", "Body", "__version__"]
