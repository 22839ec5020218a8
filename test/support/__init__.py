"""Helpers shared by the tests under test/: processes, probe nodes, waits, and the controller and
publisher processes the tests start. Importable as ``support`` (pytest.ini puts test/ on the path);
nothing here is collected as a test."""
