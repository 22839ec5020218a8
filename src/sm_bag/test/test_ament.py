"""sm_bag.ament: AMENT_PREFIX_PATH completed with the interpreter's prefix."""

import os
import sys

from sm_bag import ament


def make_prefix(path):
    (path / ament.INDEX_MARKERS).mkdir(parents=True)
    return str(path)


def test_unset_path_gets_the_interpreter_prefix_when_it_holds_an_index(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, 'prefix', make_prefix(tmp_path / 'venv'))
    environ = {}
    assert ament.complete_prefix_path(environ) == sys.prefix
    assert environ == {'AMENT_PREFIX_PATH': sys.prefix}


def test_listed_prefixes_come_first_and_the_interpreter_prefix_is_added_once(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, 'prefix', make_prefix(tmp_path / 'venv'))
    install = os.pathsep.join([str(tmp_path / 'install' / 'a'), str(tmp_path / 'install' / 'b')])
    environ = {'AMENT_PREFIX_PATH': install}
    expected = install + os.pathsep + sys.prefix
    assert ament.complete_prefix_path(environ) == expected
    assert ament.complete_prefix_path(environ) == expected       # idempotent
    assert environ['AMENT_PREFIX_PATH'] == expected


def test_an_interpreter_prefix_already_listed_is_not_repeated(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, 'prefix', make_prefix(tmp_path / 'venv'))
    environ = {'AMENT_PREFIX_PATH': os.path.join(sys.prefix, '') + os.pathsep + '/opt/ros/jazzy'}
    assert ament.search_prefixes(environ) == [os.path.join(sys.prefix, ''), '/opt/ros/jazzy']


def test_a_prefix_without_index_is_not_added_and_an_unset_path_stays_unset(tmp_path, monkeypatch):
    monkeypatch.setattr(sys, 'prefix', str(tmp_path))
    environ = {}
    assert ament.complete_prefix_path(environ) == ''
    assert environ == {}
    assert ament.search_prefixes({'AMENT_PREFIX_PATH': '/opt/ros/jazzy'}) == ['/opt/ros/jazzy']
