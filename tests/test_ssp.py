"""SSP reading: validation against the SSP 1.0 schemas, variants, bindings, hostile archives."""

from __future__ import annotations

import os
import shutil
import zipfile
from pathlib import Path

import pytest
from fixtures import sspkit as kit
from fixtures.sspkit import Binding, Comp, Conn

from orchestrator.core.errors import SspError, UserError
from orchestrator.core.execution import Execution
from orchestrator.core.ssp.read import (
    Limits,
    SspArchive,
    read_parameter_set,
    read_system,
    validate_ssp,
    variants,
)
from orchestrator.core.ssp.write import ssd_xml, ssv_xml

SSD_HEAD = (
    '<?xml version="1.0" encoding="UTF-8"?>\n'
    '<ssd:SystemStructureDescription xmlns:ssd="http://ssp-standard.org/SSP1/SystemStructureDescription" '
    'xmlns:ssc="http://ssp-standard.org/SSP1/SystemStructureCommon" version="1.0" name="x">'
)
SSD_TAIL = "</ssd:SystemStructureDescription>"


def _probe_ssd(**kw) -> bytes:
    comps = [
        Comp(
            "p",
            "resources/Probe.fmu",
            [("y", "output", "Real", "m")],
            [Binding(source="resources/p.ssv"), Binding(parameters=[("offset", "Real", 0.5, None)])],
            step_size_hint=kw.pop("hint", None),
        ),
        Comp("g", "resources/ToyGain.fmu", [("u", "input", "Real", "m"), ("y", "output", "Real", "m")]),
    ]
    conns = [Conn("p", "y", "g", "u", factor=2.0, offset=-1.0)]
    return ssd_xml("Probe system", comps, conns, units=kit.UNITS, **kw)


@pytest.fixture
def ssp(tmp_path, fmus):
    files = {"resources/p.ssv": ssv_xml("p", [("gain", "Real", 3.0, "1"), ("count", "Integer", 7, None)])}
    ssds = {
        "SystemStructure": _probe_ssd(start_time=0.0, stop_time=0.5, step_size=1e-3),
        "Alt": _probe_ssd(hint=5e-3),
    }
    return kit.make_ssp(tmp_path / "sys", fmus, ssds, files)


def _corrupt(folder: Path, member: str, text: str) -> Path:
    (folder / member).write_text(text)
    return folder


def test_project_style_archive_validates_and_reads(ssp, tmp_path):
    archive = kit.zip_folder(ssp, tmp_path / "sys.ssp")
    for source in (ssp, archive):
        checked = validate_ssp(source)
        assert sorted(Path(c.replace("!", "/")).name for c in checked) == [
            "Alt.ssd",
            "SystemStructure.ssd",
            "p.ssv",
        ]
        with SspArchive(source) as a:
            assert variants(a) == ["SystemStructure", "Alt"]
        system = read_system(source)
        assert [c.name for c in system.components] == ["p", "g"]
        p = system.component("p")
        assert p.source == "resources/Probe.fmu"
        assert p.connectors["y"].unit == "m" and p.connectors["y"].type == "Real"
        assert [(q.name, q.value) for b in p.bindings for q in b.parameters] == [
            ("gain", 3.0),
            ("count", 7),
            ("offset", 0.5),
        ]
        assert p.bindings[0].origin.endswith("p.ssv")
        (conn,) = system.connections
        assert (conn.factor, conn.offset) == (2.0, -1.0)  # ssc:LinearTransformation (fmpy misses it)
        assert (system.start_time, system.stop_time, system.step_size) == (0.0, 0.5, 1e-3)
        assert system.units["N"] == {"kg": "1", "m": "1", "s": "-2"}


def test_variant_by_name_and_by_ssd_path(ssp):
    alt = read_system(ssp, "Alt")
    assert alt.variant == "Alt" and alt.component("p").step_size_hint == 5e-3
    assert read_system(ssp / "Alt.ssd").variant == "Alt"
    with pytest.raises(SspError, match=r"no variant 'Pid' \(Pid.ssd\); variants: SystemStructure, Alt"):
        read_system(ssp, "Pid")


@pytest.mark.parametrize(
    ("member", "edit", "message", "variant"),
    [
        (
            "Alt.ssd",
            lambda _: SSD_HEAD + '<ssd:System name="s"><ssd:Bogus/></ssd:System>' + SSD_TAIL,
            r"Alt\.ssd: not a valid SSP 1\.0 SSD: .*Bogus",
            "Alt",
        ),
        (
            "resources/p.ssv",
            lambda text: text.replace('value="3.0"', 'value="three"'),
            r"p\.ssv: not a valid SSP 1\.0 SSV: .*'three'",
            None,
        ),
    ],
    ids=["schema-violation-names-the-ssd", "invalid-ssv-value-names-the-ssv"],
)
def test_invalid_document_is_refused_naming_it(ssp, member, edit, message, variant):
    _corrupt(ssp, member, edit((ssp / member).read_text()))
    with pytest.raises(SspError, match=message):
        validate_ssp(ssp)
    with pytest.raises(SspError, match=message):
        read_system(ssp, variant)


def test_invalid_inline_parameter_set_is_rejected(ssp):
    text = (ssp / "Alt.ssd").read_text().replace('value="0.5"', 'value="half"')
    _corrupt(ssp, "Alt.ssd", text)
    with pytest.raises(SspError, match=r"Alt\.ssd \(binding of 'p', inline ParameterSet\): .*'half'"):
        read_system(ssp, "Alt")


def test_non_finite_parameter_and_duplicate_parameter_are_rejected(ssp):
    # xs:double admits NaN and INF; a parameter may not
    text = ssv_xml("p", [("gain", "Real", 1.0, None)]).decode().replace('value="1.0"', 'value="INF"')
    (ssp / "resources/p.ssv").write_text(text)
    with pytest.raises(SspError, match=r"p\.ssv: parameter 'gain': Real value 'INF' is not allowed"):
        read_system(ssp)
    (ssp / "resources/p.ssv").write_bytes(
        ssv_xml("p", [("gain", "Real", 1.0, None), ("gain", "Real", 2.0, None)])
    )
    with pytest.raises(SspError, match=r"p\.ssv: parameter 'gain' is given twice"):
        read_system(ssp)


def test_wrong_document_kind_is_rejected(ssp):
    (ssp / "Alt.ssd").write_bytes(ssv_xml("p", []))
    with pytest.raises(SspError, match=r"Alt\.ssd: not an SSP 1\.0 SSD \(root element"):
        read_system(ssp, "Alt")


@pytest.mark.parametrize(
    ("xml", "message"),
    [
        ('<!DOCTYPE x [<!ENTITY e "boom">]><x>&e;</x>', "DOCTYPE and ENTITY declarations are not allowed"),
        (
            '<?xml version="1.0"?><!DOCTYPE lolz [<!ENTITY lol "lol">'
            '<!ENTITY lol2 "&lol;&lol;&lol;">]><l>&lol2;</l>',
            "DOCTYPE and ENTITY",
        ),
        ('<!DOCTYPE x SYSTEM "file:///etc/passwd"><x/>', "DOCTYPE"),
        ("<ssd:SystemStructureDescription", "not well-formed XML"),
    ],
)
def test_hostile_or_broken_xml_is_rejected(ssp, xml, message):
    _corrupt(ssp, "Alt.ssd", xml)
    with pytest.raises(SspError, match=message):
        read_system(ssp, "Alt")


def _zip(path: Path, members: dict[str, bytes], *, symlink: str | None = None) -> Path:
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
        if symlink:
            info = zipfile.ZipInfo(symlink)
            info.external_attr = (0o120777 << 16) | 0
            zf.writestr(info, "/etc/passwd")
    return path


@pytest.mark.parametrize(
    ("members", "message"),
    [
        ({"../evil.ssd": b"x"}, r"illegal member name '\.\./evil\.ssd'"),
        ({"resources/../../evil": b"x"}, "illegal member name"),
        ({"/etc/evil": b"x"}, "illegal member name '/etc/evil'"),
        ({"C:/evil": b"x"}, "illegal member name 'C:/evil'"),
        ({"a\\..\\evil": b"x"}, "illegal member name"),
    ],
)
def test_archive_path_traversal_is_rejected(tmp_path, members, message):
    path = _zip(tmp_path / "evil.ssp", {"SystemStructure.ssd": b"<x/>", **members})
    with pytest.raises(SspError, match=message):
        SspArchive(path)
    with pytest.raises(SspError, match=message):
        read_system(path)


def test_symlink_member_is_rejected(tmp_path):
    path = _zip(tmp_path / "link.ssp", {"SystemStructure.ssd": b"<x/>"}, symlink="resources/link.fmu")
    with pytest.raises(SspError, match="member 'resources/link.fmu' is a symbolic link"):
        SspArchive(path)


def test_oversized_and_too_many_members_are_rejected(tmp_path):
    big = _zip(tmp_path / "big.ssp", {"SystemStructure.ssd": b" " * 5000})
    with pytest.raises(SspError, match="is 5000 bytes, more than 1000"):
        SspArchive(big, limits=Limits(max_member_bytes=1000))
    # a small declared limit on XML: a highly compressible member stops being read at the limit
    with pytest.raises(SspError, match="larger than 100 bytes"):
        SspArchive(big, limits=Limits(max_xml_bytes=100)).read("SystemStructure.ssd")
    many = _zip(tmp_path / "many.ssp", {f"f{i}": b"" for i in range(6)})
    with pytest.raises(SspError, match="6 members, more than 5"):
        SspArchive(many, limits=Limits(max_members=5))
    total = _zip(tmp_path / "total.ssp", {f"f{i}": b"x" * 600 for i in range(3)})
    with pytest.raises(SspError, match="members total more than 1500 bytes"):
        SspArchive(total, limits=Limits(max_total_bytes=1500))


def test_not_a_zip_and_missing_path(tmp_path):
    (tmp_path / "junk.ssp").write_bytes(b"not a zip at all")
    with pytest.raises(SspError, match=r"junk\.ssp: not an SSP archive"):
        read_system(tmp_path / "junk.ssp")
    with pytest.raises(SspError, match=r"nothing\.ssp: no such SSP file or folder"):
        read_system(tmp_path / "nothing.ssp")


@pytest.mark.parametrize(
    ("source", "message"),
    [
        ("../outside.fmu", "points outside the SSP"),
        ("http://example.org/x.fmu", "only relative references into the SSP"),
        ("file:///etc/passwd", "only relative references into the SSP"),
        ("resources/Missing.fmu", "not found in"),
    ],
)
def test_component_source_must_stay_inside(ssp, source, message):
    text = (ssp / "Alt.ssd").read_text().replace('source="resources/ToyGain.fmu"', f'source="{source}"')
    _corrupt(ssp, "Alt.ssd", text)
    with pytest.raises(SspError, match=rf"Alt\.ssd: component 'g': source .*{message}"):
        read_system(ssp, "Alt")


def test_binding_source_must_stay_inside(ssp):
    text = (ssp / "Alt.ssd").read_text().replace('source="resources/p.ssv"', 'source="/etc/passwd"')
    _corrupt(ssp, "Alt.ssd", text)
    with pytest.raises(SspError, match=r"binding of 'p': parameter source '/etc/passwd' points outside"):
        read_system(ssp, "Alt")


def test_folder_symlink_out_of_the_ssp_is_rejected(ssp, tmp_path):
    secret = tmp_path / "secret.ssv"
    secret.write_bytes(ssv_xml("s", []))
    (ssp / "resources/p.ssv").unlink()
    os.symlink(secret, ssp / "resources/p.ssv")
    with pytest.raises(SspError, match=r"p\.ssv: resolves outside the SSP folder"):
        read_system(ssp)


@pytest.mark.parametrize(
    ("body", "message"),
    [
        ('<ssd:Elements><ssd:System name="inner"/></ssd:Elements>', "nested systems are not supported"),
        (
            '<ssd:Connectors><ssd:Connector name="in" kind="input"/></ssd:Connectors>'
            '<ssd:Elements><ssd:Component name="g" source="resources/ToyGain.fmu"/></ssd:Elements>'
            '<ssd:Connections><ssd:Connection startConnector="in" endElement="g" endConnector="u"/>'
            "</ssd:Connections>",
            r"connection \(system\)\.in -> g\.u: system-level connectors are not supported",
        ),
        (
            '<ssd:Elements><ssd:Component name="g" source="resources/x.ssp" '
            'type="application/x-ssp-package"/></ssd:Elements>',
            "component 'g': type 'application/x-ssp-package' is not supported",
        ),
    ],
)
def test_unsupported_structures_are_named(ssp, body, message):
    _corrupt(
        ssp,
        "Alt.ssd",
        SSD_HEAD + f'<ssd:System name="s">{body}</ssd:System>' + SSD_TAIL,
    )
    with pytest.raises(SspError, match=message):
        read_system(ssp, "Alt")


def test_read_parameter_set_from_archive(ssp, tmp_path):
    archive = kit.zip_folder(ssp, tmp_path / "a.ssp")
    with SspArchive(archive) as a:
        ps = read_parameter_set(a, "resources/p.ssv")
    assert ps.origin == f"{archive}!resources/p.ssv"
    assert [(p.name, p.type, p.value, p.unit) for p in ps.parameters] == [
        ("gain", "Real", 3.0, "1"),
        ("count", "Integer", 7, None),
    ]


def test_archive_member_read_is_bounded(tmp_path):
    path = _zip(tmp_path / "x.ssp", {"a.ssv": b"<x/>" * 10})
    a = SspArchive(path, limits=Limits(max_xml_bytes=8))
    with pytest.raises(SspError, match=r"x\.ssp!a\.ssv: larger than 8 bytes"):
        a.read("a.ssv")
    assert a.read("a.ssv", limit=100) == b"<x/>" * 10


def test_hostile_fmu_inside_an_ssp_is_rejected(ssp):
    src = ssp / "resources/ToyGain.fmu"
    bad = ssp / "resources/Bad.fmu"
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(bad, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == "modelDescription.xml":
                data = b'<!DOCTYPE x [<!ENTITY e SYSTEM "file:///etc/passwd">]>' + data.split(b"?>", 1)[1]
            zout.writestr(info, data)
    text = (ssp / "Alt.ssd").read_text().replace("resources/ToyGain.fmu", "resources/Bad.fmu")
    _corrupt(ssp, "Alt.ssd", text)
    with pytest.raises(UserError, match=r"Bad\.fmu!modelDescription\.xml: DOCTYPE and ENTITY declarations"):
        Execution(read_system(ssp, "Alt"))
    shutil.copyfile(src, bad)
    Execution(read_system(ssp, "Alt")).close()
