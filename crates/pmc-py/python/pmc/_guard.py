"""The last resort of the binding boundary: no Rust panic reaches the caller as a panic.

pyo3 turns a Rust panic into ``pyo3_runtime.PanicException``, a ``BaseException``: ``except
Exception`` does not catch it, and it ends a Dask or multiprocessing worker. Every input is
validated where it enters, so a panic is a defect of pmc; should one happen all the same, the
wrapper that :func:`guard` puts, once, around every function, method, constructor and property
of the extension raises ``pmc.InternalError`` (a ``PmcError``, hence a ``ValueError``) with the
panic's message and a bug-report hint instead. Every other exception passes through unchanged.
"""

from __future__ import annotations

import functools
import inspect
from types import BuiltinFunctionType, ModuleType
from typing import Any, Callable

__all__ = ["guard"]


def _is_panic(e: BaseException) -> bool:
    t = type(e)
    return t.__name__ == "PanicException" and t.__module__ == "pyo3_runtime"


def _guarded(f: Callable[..., Any], internal: Callable[[BaseException], BaseException]) -> Callable[..., Any]:
    @functools.wraps(f)
    def call(*args: Any, **kwargs: Any) -> Any:
        try:
            return f(*args, **kwargs)
        except BaseException as e:
            if _is_panic(e):
                raise internal(e) from None
            raise

    return call


# The types of the extension's members: methods, class methods, properties.
_METHOD = type(str.join)
_CLASSMETHOD = type(dict.__dict__["fromkeys"])
_GETSET = type(type.__dict__["__dict__"])


def _guard_class(cls: type, internal: Callable[[BaseException], BaseException]) -> None:
    for name, member in list(vars(cls).items()):
        if isinstance(member, _METHOD):
            setattr(cls, name, _guarded(member, internal))
        elif isinstance(member, _CLASSMETHOD):
            setattr(cls, name, _guarded_classmethod(getattr(cls, name), internal))
        elif isinstance(member, staticmethod):
            setattr(cls, name, staticmethod(_guarded(member.__func__, internal)))
        elif isinstance(member, BuiltinFunctionType) and name != "__new__":
            # A static method of the extension (``_from_state``): a builtin in the class dict.
            setattr(cls, name, staticmethod(_guarded(member, internal)))
        elif isinstance(member, _GETSET) and not name.startswith("__"):
            setattr(cls, name, _guarded_property(member, internal))


def _guarded_classmethod(bound: Any, internal: Callable[[BaseException], BaseException]) -> classmethod[Any, Any, Any]:
    """A class method of the extension (bound to its class), guarded; its signature kept."""

    def method(_cls: type, *args: Any, **kwargs: Any) -> Any:
        return bound(*args, **kwargs)

    wrapped = _guarded(method, internal)
    for attr in ("__module__", "__name__", "__qualname__", "__doc__"):
        setattr(wrapped, attr, getattr(bound, attr))
    del wrapped.__wrapped__  # type: ignore[attr-defined]
    sig = inspect.signature(bound)
    first = inspect.Parameter("cls", inspect.Parameter.POSITIONAL_ONLY)
    wrapped.__signature__ = sig.replace(parameters=[first, *sig.parameters.values()])  # type: ignore[attr-defined]
    return classmethod(wrapped)


def _guarded_property(member: Any, internal: Callable[[BaseException], BaseException]) -> property:
    """A property of the extension, guarded; its docstring kept."""
    getter = _guarded(member.__get__, internal)

    def get(self: Any) -> Any:
        return getter(self)

    get.__name__ = member.__name__
    get.__doc__ = member.__doc__
    return property(get, doc=member.__doc__)


def guard(module: ModuleType) -> None:
    """Wrap every public function and every class's members of the extension ``module``."""
    internal = module._internal_error_from_panic
    for name, obj in list(vars(module).items()):
        if name.startswith("__") or name == "_internal_error_from_panic":
            continue
        if isinstance(obj, BuiltinFunctionType):
            setattr(module, name, _guarded(obj, internal))
        elif isinstance(obj, type) and not issubclass(obj, BaseException):
            _guard_class(obj, internal)
