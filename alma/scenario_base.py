"""What the scenario schema's readers share without the schema (`alma.scenario` re-exports it):
its errors and where its model files are. The station imports these, never the schema itself,
whose config blocks come from the behaviours (issue 13: the station imports no behaviour)."""

from pathlib import Path

MODELS_DIR = Path(__file__).resolve().parents[1] / "models"


class ScenarioError(ValueError):
    """A scenario file that cannot be used; the message is one line: `file: field: problem`."""


class ScenarioBuildError(ValueError):
    """A scenario that loaded but whose diagram cannot be built: what the building system said
    (one line; systems name the field they reject, e.g. `force_walking.max_speed: must be > 0`).
    The command line adds the file."""

    def __init__(self, error: BaseException):
        text = " ".join(str(error).split()) or type(error).__name__
        field, sep, why = text.partition(": ")
        named = (
            sep
            and field.replace("_", "").replace(".", "").replace("[", "").replace("]", "").isalnum()
        )
        super().__init__(text if named else f"scenario: cannot be built or started: {text}")


def resolve_model_file(file: str) -> Path:
    path = Path(file)
    return path if path.is_absolute() else MODELS_DIR / path
