"""Scene keys: the reference in docs/scenes.md is what the declarations say, its example is a valid
scene, aliases never shadow a key; the colliders' tables are read and checked key by key and
across keys; odd files give their one-line messages."""
import re

import pytest
from scenekit import BASE, edit

from fissure.app.errors import UserError
from fissure.app.paths import repo_root
from fissure.app.scene.load import SECTIONS, TERM_TABLES, TOP_LEVEL, load_scene
from fissure.sim.keys import file_keys


def test_docs_describe_every_key():
    """docs/scenes.md has, under each table's heading, the rows the declarations give (sim.keys:
    rule, default, meaning), one for every key the loader accepts."""
    terms = tuple(TERM_TABLES)  # the terms' own tables, in registry order (sim.terms.registry)
    assert terms[:4] == ("ground", "colliders", "damping", "contact")
    assert TOP_LEVEL == ("scene", "materials", "objects", "constraints", "props", *terms, "solver", "fracture", "camera",
                         "light", "render", "measure", "presets")
    from fissure.app.scene.docs import updated

    docs = (repo_root() / "docs" / "scenes.md").read_text()
    assert updated(docs, SECTIONS) == docs, "the key tables are not the declarations': run python -m fissure.app.scene.docs"
    for section, cls in SECTIONS.items():
        heading = re.search(rf"^## `\[{re.escape(section)}\]`.*$", docs, flags=re.M)
        body = docs[heading.end():].split("\n## ", 1)[0]
        for name, f in file_keys(cls).items():
            assert f.metadata["doc"], f"[{section}] {name} has no doc"
            assert re.search(rf"^\| `{re.escape(name)}` \|", body, flags=re.M), f"[{section}] {name} undocumented"


def test_docs_example_is_a_valid_scene(tmp_path):
    docs = (repo_root() / "docs" / "scenes.md").read_text()
    (example,) = re.findall(r"```toml\n(.*?)```", docs, flags=re.S)
    (tmp_path / "example.toml").write_text(example)
    doc, shipped = load_scene(str(tmp_path / "example.toml")), load_scene("slab")
    assert doc.materials == shipped.materials and doc.constraints == shipped.constraints
    assert doc.with_overrides(preset="full").objects == shipped.with_overrides(preset="full").objects


def test_aliases_never_shadow_a_key():
    """A synonym that is itself a key of the same table would make a typo's suggestion wrong."""
    for section, cls in SECTIONS.items():
        keys = file_keys(cls)
        for name, f in keys.items():
            assert not set(f.metadata["aliases"]) & set(keys), f"[{section}] {name}"


COLLIDER = """
[[colliders]]
name = "wedge"
shape = "wedge"
size = [0.6, 0.1, 0.05]
rotation = [0.0, 90.0, 0.0]
"""


@pytest.mark.parametrize("extra, message", [
    ("velocity = [0.0, -0.5, 0.0]", None),
    ("keyframes = [[0.0, 0.0, 0.5, 0.0], [1.0, 0.0, 0.2, 0.0]]", None),
    ('shape = "cone"', None),
    ("keyframes = [[0.0, 0.0, 0.5, 0.0], [0.0, 0.0, 0.2, 0.0]]",
     "slab.toml: colliders[0].keyframes[1] = [0.0, 0.0, 0.2, 0.0]: times must be >= 0 and increase"),
    ("keyframes = [[0.0, 0.0, 0.5]]",
     "slab.toml: colliders[0].keyframes[0] = [0.0, 0.0, 0.5]: expected [t, x, y, z] (expected a list of 4 numbers)"),
    ("keyframes = [[0.0, 0.0, 0.5, 0.0]]\nvelocity = [1.0, 0.0, 0.0]",
     "slab.toml: colliders[0].keyframes = [[0.0, 0.0, 0.5, 0.0]]: give keyframes or velocity, not both (the first "
     "keyframe is the start)"),
    ("friction = -1", "slab.toml: colliders[0].friction = -1: must be >= 0"),
])
def test_colliders_are_read_and_checked(load, extra, message):
    if extra.startswith("shape"):
        text = BASE + COLLIDER.replace('shape = "wedge"', extra)
        message = 'slab.toml: colliders[0].shape = "cone": must be one of "plane", "box", "sphere", "cylinder", "wedge"'
    else:
        text = BASE + COLLIDER + extra + "\n"
    if message is None:
        (c,) = load(text).colliders
        assert c.shape == "wedge" and c.size == (0.6, 0.1, 0.05) and c.rotation == (0.0, 90.0, 0.0)
        assert c.keyframes == () or (c.center == (0.0, 0.5, 0.0) and len(c.keyframes) == 2)
        return
    with pytest.raises(UserError) as err:
        load(text)
    assert str(err.value) == message


def test_a_collider_needs_the_size_its_shape_uses(load):
    with pytest.raises(UserError) as err:
        load(BASE + COLLIDER.replace("size = [0.6, 0.1, 0.05]", "size = [0.6, 0.0, 0.05]"))
    assert str(err.value) == "slab.toml: colliders[0].size = [0.6, 0.0, 0.05]: a wedge needs components 1, 2, 3 > 0"
    with pytest.raises(UserError, match=r"colliders\[0\].size: missing"):
        load(BASE + COLLIDER.replace("size = [0.6, 0.1, 0.05]\n", ""))
    plane = BASE + COLLIDER.replace('shape = "wedge"', 'shape = "plane"').replace("size = [0.6, 0.1, 0.05]\n", "")
    assert load(plane).colliders[0].size is None


def test_a_byte_order_mark_is_not_a_statement_and_a_folder_is_not_a_mesh(load, tmp_path):
    assert load("\ufeff" + BASE).name == "slab"
    (tmp_path / "rock.msh").mkdir()
    with pytest.raises(UserError) as err:
        load(edit("size = [1.0, 0.125, 0.5]", 'mesh = "rock.msh"'))
    assert str(err.value) == (f'slab.toml: objects[0].mesh = "rock.msh": is a folder ({tmp_path / "rock.msh"}), '
                              "expected a tet mesh file")


@pytest.mark.parametrize("name", ["../../elsewhere", "/tmp/abs", "..", ".", "a\\\\b", "a\\u0007b", "x" * 101])
def test_a_scene_name_is_one_folder_name(load, name):
    """[scene] name becomes out/NAME: a path, `..` or a control character would write (and with
    --force delete) outside out/."""
    with pytest.raises(UserError) as err:
        load(edit("[scene]\n", f'[scene]\nname = "{name}"\n'))
    assert str(err.value).startswith("slab.toml: scene.name = ") and "\n" not in str(err.value)


def test_a_scene_name_may_have_spaces_and_dots_and_a_stem_that_is_no_name_is_refused(load):
    assert load(edit("[scene]\n", '[scene]\nname = "steak v2.1 (final)"\n')).name == "steak v2.1 (final)"
    assert load(BASE, name="my..scene.toml").name == "my..scene"
    with pytest.raises(UserError) as err:
        load(BASE, name="a\tb.toml")
    assert str(err.value).startswith("a\tb.toml: scene.name (the file's stem; set [scene] name) = ")


def test_more_colliders_than_the_solver_holds_are_refused_when_read(load):
    from fissure.sim.terms.contact.collider_spec import MAX_COLLIDERS

    def colliders(n):
        return "".join(COLLIDER.replace('name = "wedge"', f'name = "wedge{i}"') for i in range(n))

    assert len(load(BASE + colliders(MAX_COLLIDERS)).colliders) == MAX_COLLIDERS
    with pytest.raises(UserError) as err:
        load(BASE + colliders(MAX_COLLIDERS + 1))
    assert str(err.value) == f"slab.toml: colliders: {MAX_COLLIDERS + 1} [[colliders]] tables: at most {MAX_COLLIDERS}"
