"""The one error hierarchy of diviseme: every user-facing failure is a DivisemeError."""

from __future__ import annotations

import errno

__all__ = [
    "DivisemeError",
    "InputError",
    "UnknownPhonemeError",
    "DatabaseError",
    "StageError",
    "RenderError",
    "SpeechError",
    "ManifestError",
    "UsageError",
    "SystemFailure",
    "describe_os_error",
]


class DivisemeError(Exception):
    """Base class. ``where`` names the file, line, interval or prim path at fault."""

    def __init__(self, message: str, where: str | None = None):
        self.message = message
        self.where = where
        super().__init__(f"{where}: {message}" if where else message)


class InputError(DivisemeError):
    """A phoneme file, utterance or option value that cannot be used."""


class UnknownPhonemeError(InputError):
    """A phoneme symbol that no table knows; the message suggests near ones."""


class DatabaseError(DivisemeError):
    """A di-viseme database, viseme table or parameter file that fails its checks."""


class StageError(DivisemeError):
    """A USD stage, head asset or mapping that cannot be used."""


class RenderError(DivisemeError):
    """A render that cannot start or a frame that cannot be written."""


class SpeechError(DivisemeError):
    """Text-to-speech or forced alignment that failed or does not match."""


class ManifestError(DivisemeError):
    """A batch manifest with problems; ``problems`` lists every one found."""

    def __init__(self, message: str, where: str | None = None, problems: list[str] | None = None):
        self.problems = list(problems or [])
        if self.problems:
            message = message + "\n" + "\n".join(f"  {p}" for p in self.problems)
        super().__init__(message, where)


class UsageError(DivisemeError):
    """Command-line options that do not go together."""


class SystemFailure(DivisemeError):
    """The system refused a read or write: a full disk, a read-only folder, no permission."""

    @classmethod
    def from_os_error(cls, exc: OSError, where: str | None = None) -> SystemFailure:
        return cls(describe_os_error(exc), where or _filename(exc))


#: what each environmental failure means for the user, by errno
_MEANINGS = {
    errno.ENOSPC: "no space left on the device",
    errno.EDQUOT: "disk quota exceeded",
    errno.EROFS: "the file system is read-only",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.EISDIR: "a folder stands where a file is wanted",
    errno.ENOTDIR: "a file stands where a folder is wanted",
    errno.ENAMETOOLONG: "the file name is too long",
    errno.ENOENT: "no such file or folder",
    errno.EEXIST: "it already exists",
    errno.ELOOP: "too many symbolic links (or a link where none is allowed)",
    errno.EMFILE: "too many open files",
    errno.EIO: "input/output error",
}


def _filename(exc: OSError) -> str | None:
    name = exc.filename if exc.filename is not None else exc.filename2
    return None if name is None else str(name)


def describe_os_error(exc: OSError) -> str:
    """One phrase for an OSError: its meaning and errno name, e.g. 'no space left ... (ENOSPC)'."""
    code = exc.errno
    name = errno.errorcode.get(code, "") if code is not None else ""
    meaning = _MEANINGS.get(code) or (exc.strerror or str(exc) or exc.__class__.__name__)
    return f"{meaning} ({name})" if name else meaning
