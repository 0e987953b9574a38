"""What a result records about the code that made it (canny_twin.provenance)."""

from __future__ import annotations

import subprocess

from canny_twin import provenance


def _git(repo, *args: str) -> str:
    return subprocess.run(["git", "-c", "user.name=t", "-c", "user.email=t@t", *args], cwd=repo,
                          check=True, capture_output=True, text=True).stdout.strip()  # fmt: skip


def test_a_commit_is_dirty_for_changed_code_not_for_results_or_prose(tmp_path, monkeypatch):
    (tmp_path / "results").mkdir()
    (tmp_path / "docs").mkdir()
    files = {"code.py": "x = 1\n", "results/run.json": "{}\n", "README.md": "a\n",
             "docs/notes.md": "b\n"}  # fmt: skip
    for name, text in files.items():
        (tmp_path / name).write_text(text)
    _git(tmp_path, "init", "-q")
    _git(tmp_path, "add", "-A")
    _git(tmp_path, "commit", "-qm", "start")
    head = _git(tmp_path, "rev-parse", "HEAD")
    monkeypatch.setattr(provenance, "REPO", tmp_path)
    assert provenance.git_commit() == head
    # an earlier run's results and edited prose leave the code as committed
    for name in ("results/run.json", "README.md", "docs/notes.md"):
        (tmp_path / name).write_text("changed\n")
    (tmp_path / "untracked.py").write_text("y = 2\n")
    assert provenance.git_commit() == head
    (tmp_path / "code.py").write_text("x = 2\n")
    assert provenance.git_commit() == head + "+dirty"
