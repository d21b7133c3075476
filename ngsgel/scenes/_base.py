"""What every scene shares: typed settings with units, presets, parsing of ``--set k=v``."""
from dataclasses import dataclass
import json
import os


@dataclass(frozen=True)
class Setting:
    default: object
    unit: str
    help: str
    choices: tuple = ()
    low: float = None       # allowed range (inclusive), checked for numbers
    high: float = None

    def parse(self, name, text):
        """Convert a command-line string to this setting's type and check it."""
        kind = type(self.default)
        try:
            if kind is bool:
                if str(text).lower() in ("1", "true", "yes", "on"):
                    value = True
                elif str(text).lower() in ("0", "false", "no", "off"):
                    value = False
                else:
                    raise ValueError
            elif kind is int:
                value = int(text)
            elif kind is float:
                value = float(text)
            else:
                value = str(text)
        except ValueError:
            raise ValueError(f"setting {name} must be {kind.__name__}, got {text!r}") from None
        return self.check(name, value)

    def check(self, name, value):
        if self.choices and value not in self.choices:
            raise ValueError(f"setting {name} must be one of {list(self.choices)}, got {value!r}")
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            if value != value or (self.low is not None and value < self.low) or \
                    (self.high is not None and value > self.high):
                raise ValueError(f"setting {name} = {value!r} is outside the allowed range "
                                 f"[{self.low}, {self.high}] {self.unit}".rstrip())
        return value


class Scene:
    """A paper benchmark: geometry + parameters + probes + figures, in one short file."""
    name = ""
    title = ""
    settings = {}
    presets = {"fast": {}, "paper": {}}
    default_preset = "paper"

    def resolve(self, preset=None, overrides=None):
        """Settings = defaults ← preset ← overrides (strings from --set or typed values)."""
        preset = preset or self.default_preset
        if preset not in self.presets:
            raise ValueError(f"preset must be one of {sorted(self.presets)}, got {preset!r}")
        values = {k: s.default for k, s in self.settings.items()}
        values.update(self.presets[preset])
        for key, value in (overrides or {}).items():
            if key not in self.settings:
                raise ValueError(f"scene '{self.name}' has no setting '{key}'; its settings are "
                                 f"{sorted(self.settings)}")
            s = self.settings[key]
            values[key] = s.parse(key, value) if isinstance(value, str) else s.check(key, value)
        values["preset"] = preset
        return values

    def run(self, params, out, *, vtk=True, quiet=True):   # pragma: no cover - interface
        raise NotImplementedError

    def describe(self):
        lines = [f"{self.name}: {self.title}"]
        for k, s in self.settings.items():
            extra = f" (one of {list(s.choices)})" if s.choices else ""
            lines.append(f"    {k} = {s.default!r} {s.unit}  {s.help}{extra}")
        for p, v in self.presets.items():
            lines.append(f"    preset {p}: {v or 'defaults'}")
        return "\n".join(lines)


def write_json(path, data):
    os.makedirs(os.path.dirname(path) or ".", exist_ok=True)
    with open(path, "w") as f:
        json.dump(data, f, indent=2, default=float)
