"""Plugins that connect jointtime to other libraries.

Each submodule imports its library only when used, so ``import
jointtime.contrib.NAME`` works without it and the first use says what to
install.

- :mod:`jointtime.contrib.roboplan`: a time parameteriser for roboplan
  (``pip install "jointtime[roboplan]"``).
"""
