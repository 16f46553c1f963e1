"""``geonav world generate|show|verify`` in process: output, progress, one-line errors."""

from __future__ import annotations

import json

import cv2
import pytest

from services.cli.main import main

SMALL = ["--blocks", "1", "--size-m", "160", "--mpp", "0.5", "--builtin-sizes"]


def test_generate_show_verify(tmp_path, capsys):
    out = tmp_path / "w"
    assert main(["world", "generate", "--seed", "3", "--out", str(out), *SMALL, "--json"]) == 0
    cap = capsys.readouterr()
    summary = json.loads(cap.out)
    assert summary["maps"] == ["synthetic_block_0"] and summary["sizes_source"] == "builtin"
    assert "block 1/1" in cap.err  # progress goes to stderr
    png = tmp_path / "map.png"
    assert main(["world", "show", str(out), "--map", "synthetic_block_0", "--out", str(png)]) == 0
    img = cv2.imread(str(png))
    assert img is not None and img.shape[2] == 3
    assert "landmarks" in capsys.readouterr().out
    assert main(["world", "verify", str(out), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["ok"] and report["descriptions_ambiguous"] == 0 and report["descriptions_checked"] > 0


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["world", "generate", "--seed", "-2", "--out", "{tmp}/a", *SMALL], "seed must be"),
        (["world", "generate", "--seed", "1", "--out", "{tmp}/a", "--blocks", "0"], "blocks must be"),
        (["world", "generate", "--seed", "1", "--out", "{tmp}/a", "--mpp", "5"], "mpp must be"),
        (["world", "generate", "--seed", "1", "--out", "{tmp}/a", "--sizes", "{tmp}/none.csv"], "is not a file"),
        (["world", "show", "{tmp}/nope", "--map", "m", "--out", "{tmp}/x.png"], "is not a directory"),
        (["world", "verify", "{tmp}/nope"], "is not a directory"),
    ],
)
def test_bad_input_is_one_line_and_non_zero(tmp_path, capsys, argv, message):
    code = main([a.replace("{tmp}", str(tmp_path)) for a in argv])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 1 and len(err) == 1 and message in err[0] and err[0].startswith("geonav world: error:")


def test_usage_errors_exit_2(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["world", "generate", "--seed", "x", "--out", "o"])
    assert exc.value.code == 2
    with pytest.raises(SystemExit) as exc:
        main(["world", "--help"])
    assert exc.value.code == 0
    assert "generate" in capsys.readouterr().out


def test_show_unknown_map_and_verify_corrupt(tmp_path, capsys, world_dir):
    assert main(["world", "show", str(world_dir), "--map", "nope", "--out", str(tmp_path / "x.png")]) == 1
    assert "no map 'nope'" in capsys.readouterr().err
    bad = tmp_path / "bad"
    (bad / "cityrefer").mkdir(parents=True)
    (bad / "cityrefer" / "objects.json").write_text("[1, 2")
    assert main(["world", "verify", str(bad)]) == 1
    assert "cityrefer/objects.json: not valid JSON" in capsys.readouterr().err


def test_verify_checks_sha256_of_listed_files(tmp_path, capsys, world_dir):
    import hashlib
    import shutil

    root = tmp_path / "real"
    shutil.copytree(world_dir, root)
    (root / "manifest.json").unlink()  # not marked synthetic: checksums are compared
    digest = hashlib.sha256((root / "cityrefer" / "objects.json").read_bytes()).hexdigest()
    inv = tmp_path / "inventory.json"
    entries = [
        {"path": "data/cityrefer/objects.json", "sha256": digest},
        {"path": "data/processed_citynav/citynav_val_seen.json", "sha256": "0" * 64},
        {"path": "data/cityrefer/absent.json", "sha256": "1" * 64},
    ]
    inv.write_text(json.dumps({"input_sha256": entries}))
    assert main(["world", "verify", str(root), "--inventory", str(inv)]) == 1
    out, err = capsys.readouterr()
    assert "sha256       ok: cityrefer/objects.json" in out
    assert "sha256 mismatch: citynav/citynav_val_seen.json" in out  # processed_citynav/ → citynav/
    assert "skipped: data/cityrefer/absent.json (not in this dataset)" in out
    assert "SHA-256" in err and "verify: FAILED" in out
