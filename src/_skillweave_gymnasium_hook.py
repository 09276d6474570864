"""Registers skillweave's ``skillweave/<Name>-v0`` ids as soon as Gymnasium is imported.

Gymnasium >= 1.0 no longer loads the ``gymnasium.envs`` entry points of installed packages, so without this
``gym.make("skillweave/GearAssembly-v0")`` would need an ``import skillweave.envs`` first. The wheel installs
``skillweave-gymnasium.pth`` into site-packages; its one line imports this module at interpreter start-up.

Start-up pays for this module only (standard library ``sys``, no skillweave, no Gymnasium): it puts a finder at
the front of ``sys.meta_path`` that ignores every name but ``gymnasium``. When ``gymnasium`` is imported, the
finder removes itself, lets the real finders locate the package, and wraps its loader so that, once
``gymnasium/__init__.py`` has run, ``skillweave.envs.register_envs()`` registers the ids. Those are
``module:Class`` strings, so MuJoCo and torch load only when ``gym.make`` builds an environment.
"""

import sys  # the only import at start-up (no __future__ either: it costs more than the rest of this module)

ENVS_MODULE = "skillweave.envs"


def register_skillweave_envs() -> None:
    """Register the ids now; a no-op when skillweave is not importable (uninstalled, the .pth left behind)."""
    if ENVS_MODULE in sys.modules:
        # Gymnasium is being imported by skillweave.envs itself (or it ran already): it registers the ids.
        return
    try:
        from importlib import import_module

        import_module(ENVS_MODULE).register_envs()
    except ModuleNotFoundError as e:
        if e.name not in ("skillweave", ENVS_MODULE):
            _warn(e)
    except Exception as e:  # a broken skillweave must not make `import gymnasium` fail for everyone
        _warn(e)


def _warn(error: BaseException) -> None:
    import warnings

    warnings.warn(f"skillweave could not register its Gymnasium environments: {error!r}", RuntimeWarning,
                  stacklevel=2)


class _RegisterAfterExec:
    """Gymnasium's own loader, registering skillweave's ids once the package has executed."""

    def __init__(self, loader) -> None:
        self._loader = loader

    def __getattr__(self, name: str):
        return getattr(self._loader, name)

    def create_module(self, spec):
        return self._loader.create_module(spec)

    def exec_module(self, module) -> None:
        # gymnasium keeps its real loader (resource readers, reloads); this wrapper lives for one import only
        module.__loader__ = self._loader
        if module.__spec__ is not None:
            module.__spec__.loader = self._loader
        self._loader.exec_module(module)
        register_skillweave_envs()


class GymnasiumImportHook:
    """A ``sys.meta_path`` finder that acts once, on the import of the top-level ``gymnasium`` package."""

    @classmethod
    def find_spec(cls, name: str, path=None, target=None):
        if name != "gymnasium":
            return None
        uninstall()
        from importlib.util import find_spec

        spec = find_spec(name)
        if spec is None or spec.loader is None:
            return None
        spec.loader = _RegisterAfterExec(spec.loader)
        return spec


def install() -> None:
    """Arm the hook (idempotent); register at once if Gymnasium is already imported."""
    if "gymnasium" in sys.modules:
        register_skillweave_envs()
    elif GymnasiumImportHook not in sys.meta_path:
        sys.meta_path.insert(0, GymnasiumImportHook)


def uninstall() -> None:
    """Disarm the hook."""
    while GymnasiumImportHook in sys.meta_path:
        sys.meta_path.remove(GymnasiumImportHook)


install()
