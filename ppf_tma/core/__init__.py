"""The filter core: numpy and scipy only, never ROS.

Modules: :mod:`models` (motion and measurement models), :mod:`possibility` (water pouring,
maximum-entropy sampling), :mod:`resampling`, :mod:`filters`, :mod:`scenario`, :mod:`crlb`,
:mod:`metrics` and :mod:`montecarlo`.
"""
