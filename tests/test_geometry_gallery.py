"""The gallery command writes a Rerun recording holding every part and its water at a few fills."""

import numpy as np
import pytest
import rerun as rr
import rerun.chunk

from catchwater_model.parts import CATALOGUE
from viz import gallery

POSITIONS = "Mesh3D:vertex_positions"
TRIANGLES = "Mesh3D:triangle_indices"
TRANSLATION = "Transform3D:translation"


def read_components(path) -> dict[str, dict[str, np.ndarray]]:
    """entity path → component → its last logged value, for the gallery's meshes and transforms."""
    store = rerun.chunk.RrdReader(path).store()
    found: dict[str, dict[str, np.ndarray]] = {}
    for chunk in store.stream().filter(content="/gallery/**", components=[POSITIONS, TRIANGLES, TRANSLATION]):
        batch = chunk.to_record_batch()
        entry = found.setdefault(chunk.entity_path, {})
        for name in (POSITIONS, TRIANGLES, TRANSLATION):
            if name in batch.schema.names:
                entry[name] = np.array(batch.column(name).to_pylist()[-1])
    return found


@pytest.fixture
def strict_rerun():
    previous = rr.strict_mode()
    rr.set_strict_mode(True)
    yield
    rr.set_strict_mode(previous)


def test_gallery_records_every_part_and_its_water(tmp_path, strict_rerun):
    out = tmp_path / "gallery.rrd"
    assert gallery.main(["--save", str(out), "--sections", "16"]) == 0
    logged = read_components(out)
    places = set()
    for name in CATALOGUE:
        part = logged[f"/gallery/parts/{name}"]
        vertices, triangles = part[POSITIONS], part[TRIANGLES]
        assert vertices.shape[1] == 3 and len(triangles) > 100
        assert triangles.min() >= 0 and triangles.max() < len(vertices)
        places.add(tuple(part[TRANSLATION].ravel().tolist()))
        for fill in gallery.FILLS:
            water = logged[f"/gallery/water/{name}/{fill:g}"]
            assert len(water[TRIANGLES]) > 0 and water[TRIANGLES].max() < len(water[POSITIONS])
            places.add(tuple(water[TRANSLATION].ravel().tolist()))
    assert len(places) == len(CATALOGUE) * (1 + len(gallery.FILLS)), "no two exhibits stand in the same place"


def test_gallery_rejects_a_bad_section_count(tmp_path, capsys):
    with pytest.raises(SystemExit):
        gallery.main(["--save", str(tmp_path / "x.rrd"), "--sections", "12"])
    assert "multiple of 8" in capsys.readouterr().err
