"""doc/plant.md's constants table gives every `PlantParams` field at its default value."""
import dataclasses
import re

import pytest

from dualpam_sim.physics.params import PlantParams

from helpers import ROOT

PAGE = ROOT / 'doc' / 'plant.md'


def table_values() -> dict:
    """{field: value as printed} from the table of the section 'Constants (`PlantParams`)'."""
    section = PAGE.read_text(encoding='utf-8').split('## Constants (`PlantParams`)')[1]
    section = section.split('\n## ')[0]
    return dict(re.findall(r'^\| `(\w+)` \| ([^|]+?) \|', section, re.M))


def test_every_field_is_in_the_table_at_its_default():
    """Printed to 4 significant digits or more; tuples element by element."""
    printed = table_values()
    params = PlantParams()
    assert set(printed) == {f.name for f in dataclasses.fields(params)}
    for name, text in printed.items():
        value = getattr(params, name)
        if isinstance(value, tuple):
            shown = tuple(float(v) for v in text.strip('()').split(','))
            assert shown == pytest.approx(value, rel=5e-4), name
        else:
            assert float(text) == pytest.approx(value, rel=5e-4), name
