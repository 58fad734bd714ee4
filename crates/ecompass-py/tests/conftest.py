import os
import pathlib

import pytest

# The tests must exercise the installed package, not the source tree.
SOURCE = pathlib.Path(__file__).resolve().parents[1] / "python"


@pytest.fixture(autouse=True, scope="session")
def _installed_package():
    import ecompass

    location = pathlib.Path(ecompass.__file__).resolve()
    assert SOURCE not in location.parents, f"tests imported the source tree at {location}"
    yield


@pytest.fixture
def tmp_cwd(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    return tmp_path


def repo_root() -> pathlib.Path:
    return pathlib.Path(os.environ.get("ECOMPASS_REPO", pathlib.Path(__file__).resolve().parents[3]))


def broad_dir() -> pathlib.Path:
    """The BROAD trials: `ECOMPASS_BROAD_DIR`, else shared/ beside the repository, else
    /work/shared (the same places as scripts/broad_eval.py); the first that exists."""
    candidates = [repo_root().parent / "shared" / "data" / "broad", pathlib.Path("/work/shared/data/broad")]
    if "ECOMPASS_BROAD_DIR" in os.environ:
        candidates.insert(0, pathlib.Path(os.environ["ECOMPASS_BROAD_DIR"]))
    return next((d for d in candidates if d.is_dir()), candidates[0])


def shared_data(kind: str) -> pathlib.Path:
    """`../shared/data/<kind>` beside the repository (never copied into it)."""
    return repo_root().parent / "shared" / "data" / kind


def load_script(name: str):
    """The module `scripts/<name>.py` of the repository (the evaluation scripts the real-data
    checks run)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(name, repo_root() / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
