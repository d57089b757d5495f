"""Bad URDFs and hand names: one-line errors, refused XML tricks, and every way real URDFs name meshes."""

import shutil
import subprocess
import sys

import pytest
import trimesh

from conftest import FIXTURES
from gmpp_data.errors import AssetError, ConfigError, URDFError
from gmpp_data.hands import load_hand
from gmpp_data.hands.meshes import resolve_mesh_path
from gmpp_data.hands.urdf import parse_urdf

TWO_LINKS = """<robot name="r"><link name="a"/><link name="b"/>
<joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
<limit lower="{lower}" upper="{upper}" effort="1" velocity="1"/></joint></robot>"""


def one_line(error: Exception) -> bool:
    return "\n" not in str(error)


@pytest.mark.parametrize(
    "text, message",
    [
        ("<robot name='r'><link name='a'>", "malformed XML"),
        ("<robot name='r'></robot>", "no <link> elements"),
        ("<sdf/>", "expected <robot>"),
        (TWO_LINKS.format(lower="nan", upper="1"), "not finite"),
        (TWO_LINKS.format(lower="1", upper="-1"), "inverted limits"),
        (TWO_LINKS.replace('type="revolute"', 'type="floating"').format(lower=0, upper=1), "not supported"),
        (TWO_LINKS.replace('<child link="b"/>', '<child link="c"/>').format(lower=0, upper=1), "child link 'c' is not defined"),
        ("<robot name='r'><link name='a'/><link name='b'/></robot>", "expected one root link, found 2"),
        (TWO_LINKS.replace("<limit", "<nolimit").format(lower=0, upper=1), "needs <limit"),
        ("<robot name='r'><link name='a'/><link name='a'/></robot>", "used twice"),
    ],
)
def test_malformed_urdfs_give_one_line_errors(text, message):
    with pytest.raises(URDFError, match=message) as caught:
        parse_urdf(text, source="test.urdf")
    assert one_line(caught.value) and "test.urdf" in str(caught.value)


def test_entity_expansion_bomb_is_refused_without_expanding():
    lol = "".join(f'<!ENTITY lol{i} "{"&lol%d;" % (i - 1) * 10}">' for i in range(1, 10))
    bomb = f'<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY lol0 "lol">{lol}]><robot name="&lol9;"><link name="a"/></robot>'
    with pytest.raises(URDFError, match="declares XML entities"):
        parse_urdf(bomb)


def test_external_entity_is_refused_and_the_file_is_not_read(tmp_path):
    secret = tmp_path / "secret.txt"
    secret.write_text("TOP-SECRET")
    text = f'<?xml version="1.0"?><!DOCTYPE robot [<!ENTITY xxe SYSTEM "file://{secret}">]><robot name="r"><link name="&xxe;"/></robot>'
    with pytest.raises(URDFError) as caught:
        parse_urdf(text)
    assert "TOP-SECRET" not in str(caught.value)


def test_missing_mesh_names_the_file(tmp_path):
    path = tmp_path / "hand.urdf"
    path.write_text('<robot name="r"><link name="palm"><visual><geometry><mesh filename="meshes/nowhere.stl"/></geometry></visual></link></robot>')
    with pytest.raises(AssetError, match=r"link 'palm': mesh 'meshes/nowhere.stl' not found") as caught:
        load_hand(str(path))
    assert one_line(caught.value)


def test_unreadable_mesh_is_an_error(tmp_path):
    (tmp_path / "broken.stl").write_text("this is not a mesh")
    path = tmp_path / "hand.urdf"
    path.write_text('<robot name="r"><link name="palm"><visual><geometry><mesh filename="broken.stl"/></geometry></visual></link></robot>')
    with pytest.raises(AssetError, match="broken.stl"):
        load_hand(str(path)).link_meshes


def test_unknown_hand_name_suggests_close_names(assets):
    with pytest.raises(AssetError, match="unknown hand 'shadow_hand'.*shadowhand") as caught:
        load_hand("shadow_hand", assets)
    assert one_line(caught.value)


def test_bad_config_files(tmp_path):
    urdf = str(FIXTURES / "tiny_hand.urdf")
    cases = {
        "name: x\nkeypoints: [{link: nowhere, xyz: [0, 0, 0]}]\n": "unknown link 'nowhere'",
        "name: x\nrest_pose: half\n": "rest_pose 'half'",
        "name: x\nexclude_link: [palm]\n": "unknown keys",
        "name: x\nkeypoints: [{link: palm, xyz: [0, nan, 0]}]\n": "three finite numbers",
        "name: x\ndrive_effort: -1\n": "positive finite",
        "name: [x\n": "not valid YAML",
    }
    for index, (text, message) in enumerate(cases.items()):
        path = tmp_path / f"c{index}.yaml"
        path.write_text(text)
        with pytest.raises(ConfigError, match=message):
            load_hand(urdf, config=path)


def test_mesh_reference_styles(tmp_path):
    """package://, relative to the URDF, relative to a mesh folder, bare name in the mesh folder, file://."""
    package = tmp_path / "my_hand_description"
    (package / "urdf").mkdir(parents=True)
    (package / "meshes" / "visual").mkdir(parents=True)
    mesh = package / "meshes" / "visual" / "finger.stl"
    trimesh.creation.box(extents=(0.01, 0.01, 0.04)).export(mesh)
    urdf = package / "urdf" / "hand.urdf"
    urdf.write_text("<robot/>")
    expected = mesh.resolve()
    assert resolve_mesh_path("package://my_hand_description/meshes/visual/finger.stl", urdf) == expected
    assert resolve_mesh_path("package://meshes/visual/finger.stl", package / "hand.urdf") == expected  # pybullet_data style
    assert resolve_mesh_path("../meshes/visual/finger.stl", urdf) == expected
    assert resolve_mesh_path("visual/finger.stl", urdf, mesh_dir=package / "meshes") == expected
    assert resolve_mesh_path("somewhere/else/finger.stl", urdf, mesh_dir=package / "meshes" / "visual") == expected
    assert resolve_mesh_path(f"file://{mesh}", urdf) == expected
    assert resolve_mesh_path(str(mesh), None) == expected
    with pytest.raises(AssetError, match="not found"):
        resolve_mesh_path("package://other/finger.stl", urdf)


def test_gendexgrasp_layout_resolves_every_mesh(assets):
    """All five MultiDex hands load (every mesh found) through urdf_assets_meta.json."""
    for name in ("ezgripper", "barrett", "robotiq_3finger", "allegro", "shadowhand"):
        meshes = load_hand(name, assets).link_meshes
        assert sum(m is not None for m in meshes.values()) >= 5


def test_folder_of_urdfs_as_assets(tmp_path):
    folder = tmp_path / "my_hands"
    folder.mkdir()
    shutil.copy(FIXTURES / "tiny_hand.urdf", folder / "tiny.urdf")
    hand = load_hand("tiny", folder)
    assert hand.dof == 4 and len(hand.keypoints) == 6


CLI_CASES = [
    ("<robot name='r'><link name='a'>", "malformed XML"),
    (TWO_LINKS.format(lower="nan", upper="1"), "not finite"),
    (TWO_LINKS.format(lower="1", upper="-1"), "inverted limits"),
    ("<robot name='r'></robot>", "no <link>"),
]


@pytest.mark.slow
@pytest.mark.parametrize("text, message", CLI_CASES)
def test_cli_check_bad_urdf_exits_2_with_one_line(text, message, tmp_path):
    path = tmp_path / "bad.urdf"
    path.write_text(text)
    result = subprocess.run([sys.executable, "-m", "cli.main", "assets", "check", str(path)], capture_output=True, text=True)
    assert result.returncode == 2
    assert "Traceback" not in result.stderr
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and message in lines[0] and "bad.urdf" in lines[0]


def test_cli_too_many_links_and_unknown_hand(tmp_path, assets):
    links = "".join(f'<link name="l{i}"><visual><geometry><box size="0.01 0.01 0.01"/></geometry></visual></link>' for i in range(40))
    joints = "".join(
        f'<joint name="j{i}" type="revolute"><parent link="l{i}"/><child link="l{i + 1}"/><origin xyz="0 0 0.01"/><limit lower="0" upper="1" effort="1" velocity="1"/></joint>'
        for i in range(39)
    )
    path = tmp_path / "long.urdf"
    path.write_text(f'<robot name="long">{links}{joints}</robot>')
    for args in (["assets", "check", str(path)], ["assets", "show", "no_such_hand", "--assets", str(assets)]):
        result = subprocess.run([sys.executable, "-m", "cli.main", *args], capture_output=True, text=True)
        assert result.returncode == 2 and "Traceback" not in result.stderr
        assert len(result.stderr.strip().splitlines()) == 1
