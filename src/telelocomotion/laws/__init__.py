"""The paper's laws: small pure functions of floats, each named after its equation's label.

- :mod:`.lipm`: the LIP (``LIPeqmain`` .. ``orbitalslopeeq``);
- :mod:`.similarity`: dynamic similarity (``dynsimkinconst``, ``dynsimdynconst``);
- :mod:`.bilateral`: DBFT, the bilateral coupling (``robotfeedforward`` .. ``virtualspringeq``);
- :mod:`.step_placement`: the step law (``steplengtheq``, ``steplengtheqfinal``);
- :mod:`.hlip`: H-LIP step-to-step dynamics;
- :mod:`.gait`: the contact detector and the lever rule that the gait state machines (in the
  controller) use.
- :mod:`.support`: the support polygon of the feet and the projection of a CoP onto it (the
  LIP plant's ``double_support_cop = "hull"``; not kernels: it takes tuples of points).

Each law is one kernel under its plain name (``lipm.dcm``): floats in, floats out, no checks, no
raise, so that numba compiles it as it is. Its checked form is :mod:`.checked` ``.<name>``
(``checked.dcm``), a thin wrapper that checks every argument and returns the kernel's result;
:mod:`.similarity` converts between :class:`~telelocomotion.params.Body` records and is no
kernel (docs/architecture.md, "Laws and kernels").

They know nothing of plants, pilots or loops; everything else imports them.
"""
