"""Samples CSV and the journal: crash safety, and errors that name the column."""
import dataclasses
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from torque_calib_ros.core.errors import InputError
from torque_calib_ros.core.files.atomic import write_atomic
from torque_calib_ros.core.files.samples import (_FORMAT_BLOCK, _parse_fast, _parse_rows,
                                                 format_blocks, format_table, read_samples,
                                                 SampleJournal, Samples, write_samples)

ROOT = pathlib.Path(__file__).resolve().parents[1]
JOINTS = ['a', 'b']
SENSORS = ['s1', 's2', 's3']


def test_journal_rows_survive_a_crash_mid_append(tmp_path):
    path = tmp_path / 'journal.csv'
    journal = SampleJournal(path, JOINTS, SENSORS)
    for k in range(3):
        journal.append(float(k), 0.5, (0.0, 0.0, 0.05), [0.1 * k, 0.2], [1.0, 2.0, 3.0 + k])
    with open(path, 'a') as f:
        f.write('3.0,0.5,0.0,0.0')          # the process died inside a write
    again = SampleJournal(path, JOINTS, SENSORS)   # a restart resumes from the journal
    samples = again.read()
    assert len(samples) == 3
    np.testing.assert_allclose(samples.readings[:, 2], [3.0, 4.0, 5.0])
    np.testing.assert_allclose(samples.load_com[1], [0.0, 0.0, 0.05])
    again.append(3.0, 0.0, (0, 0, 0), [0, 0], [0, 0, 0])
    assert len(again.read()) == 4


def test_journal_for_other_sensors_is_refused_not_overwritten(tmp_path):
    path = tmp_path / 'journal.csv'
    SampleJournal(path, JOINTS, SENSORS).append(0.0, 0.0, (0, 0, 0), [0, 0], [1, 2, 3])
    before = path.read_text()
    with pytest.raises(InputError, match='written for other joints or sensors'):
        SampleJournal(path, JOINTS, ['s1', 's2'])
    assert path.read_text() == before


def test_columns_are_read_by_name_in_the_order_asked(tmp_path):
    path = tmp_path / 's.csv'
    path.write_text('z:s2,q:b,stamp,extra,q:a,load_kg,z:s1,z:s3\n'
                    '2,0.2,7,x,0.1,0.5,1,3\n')
    s = read_samples(path, JOINTS, SENSORS)
    np.testing.assert_allclose(s.positions, [[0.1, 0.2]])
    np.testing.assert_allclose(s.readings, [[1, 2, 3]])
    np.testing.assert_allclose(s.load_com, [[0, 0, 0]])      # optional columns default to 0


@pytest.mark.parametrize('text, message', [
    ('stamp,load_kg,q:a,z:s1,z:s2,z:s3\n', 'missing columns q:b'),
    ('stamp,load_kg,q:a,q:b,z:s1,z:s2,z:s3\n0,0,0,0,1,oops,3\n',
     "row 2, column z:s2: not a number: 'oops'"),
    ('stamp,load_kg,q:a,q:b,z:s1,z:s2,z:s3\n0,0,0,0,1,2\n', 'row 2 has 6 fields'),
    ('', 'empty file'),
])
def test_bad_samples_name_the_problem(tmp_path, text, message):
    path = tmp_path / 'bad.csv'
    path.write_text(text)
    with pytest.raises(InputError, match=message):
        read_samples(path, JOINTS, SENSORS)


def test_atomic_write_keeps_the_old_file_when_writing_fails(tmp_path, monkeypatch):
    path = tmp_path / 'calibration.yaml'
    write_atomic(path, 'old\n')

    def broken_fsync(fd):
        raise OSError('disk full')
    monkeypatch.setattr(os, 'fsync', broken_fsync)
    with pytest.raises(OSError):
        write_atomic(path, 'new\n')
    assert path.read_text() == 'old\n'
    assert os.listdir(tmp_path) == ['calibration.yaml']


def test_atomic_write_of_pieces_keeps_the_old_file_when_one_fails(tmp_path):
    """A table written a block at a time: all of it, or the old file if a block fails."""
    path = tmp_path / 'wrench.csv'
    write_atomic(path, iter(['a,b\n', '1,2\n', '3,4\n']))
    assert path.read_text() == 'a,b\n1,2\n3,4\n'

    def pieces():
        yield 'c,d\n'
        raise MemoryError
    with pytest.raises(MemoryError):
        write_atomic(path, pieces())
    assert path.read_text() == 'a,b\n1,2\n3,4\n'
    assert os.listdir(tmp_path) == ['wrench.csv']


def test_noise_columns_round_trip_and_stay_optional(tmp_path):
    path = tmp_path / 'noisy.csv'
    samples = Samples(np.array([0.0, 1.0]), np.array([0.0, 0.5]), np.zeros((2, 3)),
                      np.array([[0.1, 0.2], [0.3, 0.4]]), np.arange(6.0).reshape(2, 3),
                      np.array([[0.01, 0.02, 0.03], [0.04, 0.05, 0.06]]))
    write_samples(path, samples, JOINTS, SENSORS)
    assert path.read_text().splitlines()[0].endswith('z:s3,s:s1,s:s2,s:s3')
    back = read_samples(path, JOINTS, SENSORS)
    np.testing.assert_array_equal(back.noise, samples.noise)
    assert read_samples(path, JOINTS, SENSORS, loads=False).noise is None
    plain = tmp_path / 'plain.csv'
    write_samples(plain, dataclasses.replace(samples, noise=None), JOINTS, SENSORS)
    assert read_samples(plain, JOINTS, SENSORS).noise is None


@pytest.mark.parametrize('text, message', [
    ('stamp,load_kg,q:a,q:b,z:s1,z:s2,z:s3,s:s1\n0,0,0,0,1,2,3,0.1\n',
     'noise columns for some sensors only \\(missing s:s2, s:s3\\)'),
    ('stamp,load_kg,q:a,q:b,z:s1,z:s2,z:s3,s:s1,s:s2,s:s3\n0,0,0,0,1,2,3,0.1,-0.1,0.1\n',
     'row 2, column s:s2: noise is negative'),
])
def test_bad_noise_columns_are_named(tmp_path, text, message):
    path = tmp_path / 'bad.csv'
    path.write_text(text)
    with pytest.raises(InputError, match=message):
        read_samples(path, JOINTS, SENSORS)


def test_a_journal_without_noise_columns_is_resumed_without_them(tmp_path):
    path = tmp_path / 'old.csv'
    SampleJournal(path, JOINTS, SENSORS).append(0.0, 0.0, (0, 0, 0), [0, 0], [1, 2, 3])
    resumed = SampleJournal(path, JOINTS, SENSORS, noise=True)
    assert not resumed.has_noise
    resumed.append(1.0, 0.0, (0, 0, 0), [0, 0], [1, 2, 3], noise=[0.1, 0.1, 0.1])
    assert len(resumed.read()) == 2 and resumed.read().noise is None
    fresh = SampleJournal(tmp_path / 'new.csv', JOINTS, SENSORS, noise=True)
    fresh.append(0.0, 0.0, (0, 0, 0), [0, 0], [1, 2, 3], noise=[0.1, 0.2, 0.3])
    np.testing.assert_allclose(fresh.read().noise, [[0.1, 0.2, 0.3]])
    with pytest.raises(InputError, match='a row needs its noise'):
        fresh.append(1.0, 0.0, (0, 0, 0), [0, 0], [1, 2, 3])


@pytest.mark.parametrize('data', [b' \n\t\r\n', b'\x1c\x0b\n', '\u2003\n'.encode(),
                                  b'\xef\xbb\xbf', b'\xef\xbb\xbf \n'])
def test_a_file_of_white_space_is_empty_ascii_or_not(tmp_path, data):
    """As str.isspace() says: ASCII files are not decoded, so their check is on the bytes."""
    path = tmp_path / 'blank.csv'
    path.write_bytes(data)
    with pytest.raises(InputError, match='empty file'):
        read_samples(path, JOINTS, SENSORS)


def test_a_file_not_utf8_is_named_where(tmp_path):
    path = tmp_path / 'latin1.csv'
    path.write_bytes(f'{HEAD}\n0,0,0,0,1,2,3\n'.encode() + b'0,0,0,0,1,2,3 # Gr\xf6\xdfe\n')
    with pytest.raises(InputError, match=r"not a CSV file \('utf-8' codec can't decode byte "
                       r'0xf6 in position 69: invalid start byte\)'):
        read_samples(path, JOINTS, SENSORS)


@pytest.mark.parametrize('lead, end', [('', '\n'), ('\ufeff', '\n'), ('', ''), ('\ufeff', '')])
def test_ascii_and_other_files_read_alike(tmp_path, lead, end):
    """A byte-order mark makes a file non-ASCII, decoded: the same samples, or the same error."""
    path = tmp_path / 'f.csv'
    path.write_text(f'{lead}{HEAD},note\n0,0,0.5,0.25,1,2,3,x{end}', encoding='utf-8')
    np.testing.assert_array_equal(read_samples(path, JOINTS, SENSORS).positions, [[0.5, 0.25]])
    path.write_text(f'{lead}{HEAD}', encoding='utf-8')   # no line end: the last letter is lost
    with pytest.raises(InputError, match='missing columns z:s3'):
        read_samples(path, JOINTS, SENSORS)


def moving_samples(m=4):
    rng = np.random.default_rng(5)
    return Samples(np.arange(m) * 0.001, np.zeros(m), np.zeros((m, 3)), rng.normal(size=(m, 2)),
                   rng.normal(size=(m, 3)), velocities=rng.normal(size=(m, 2)),
                   accelerations=rng.normal(size=(m, 2)))


def test_motion_columns_round_trip_exactly(tmp_path):
    path = tmp_path / 'moving.csv'
    samples = moving_samples()
    write_samples(path, samples, JOINTS, SENSORS, extra={'true_fx': np.arange(4.0)})
    assert path.read_text().splitlines()[0] == (
        'stamp,load_kg,load_com_x,load_com_y,load_com_z,q:a,q:b,v:a,v:b,a:a,a:b,z:s1,z:s2,z:s3,'
        'true_fx')
    back = read_samples(path, JOINTS, SENSORS, extra=('true_fx',))
    for field in ('stamp', 'positions', 'velocities', 'accelerations', 'readings'):
        np.testing.assert_array_equal(getattr(back, field), getattr(samples, field))
    np.testing.assert_array_equal(back.extra['true_fx'], np.arange(4.0))
    assert read_samples(path, JOINTS, SENSORS, extra=('true_fy',)).extra is None
    still = tmp_path / 'still.csv'
    write_samples(still, dataclasses.replace(samples, velocities=None, accelerations=None),
                  JOINTS, SENSORS)
    back = read_samples(still, JOINTS, SENSORS)
    assert back.velocities is None and back.accelerations is None


def test_a_table_is_each_row_formatted_as_its_line_across_blocks():
    rng = np.random.default_rng(4)
    table = rng.normal(size=(_FORMAT_BLOCK + 3, 4)) * 10.0 ** rng.integers(-20, 20, size=4)
    table[5] = [np.nan, np.inf, -0.0, 1e300]
    formats = ['%r', '%.12g', '%.4g', '%.3g']
    line = ','.join(formats) + '\n'
    assert format_table(['a', 'b', 'c', 'd'], table, formats) == 'a,b,c,d\n' + ''.join(
        line % tuple(row) for row in table.tolist())
    assert format_table(['a'], np.zeros((0, 1)), ['%r']) == 'a\n'
    assert len(list(format_blocks(['a', 'b', 'c', 'd'], table, formats))) == 3   # header, 2


def test_the_row_reader_and_the_fast_reader_agree(tmp_path):
    """A blank line sends the file to the row reader: same numbers, rows as in the file."""
    path = tmp_path / 'moving.csv'
    write_samples(path, moving_samples(), JOINTS, SENSORS)
    lines = path.read_text().splitlines(keepends=True)
    gapped = tmp_path / 'gapped.csv'
    gapped.write_text(''.join(lines[:3] + ['\n'] + lines[3:]))
    fast, rows = read_samples(path, JOINTS, SENSORS), read_samples(gapped, JOINTS, SENSORS)
    for field in ('stamp', 'positions', 'velocities', 'accelerations', 'readings'):
        np.testing.assert_array_equal(getattr(fast, field), getattr(rows, field))
    assert list(fast.file_rows()) == [2, 3, 4, 5] and list(rows.file_rows()) == [2, 3, 5, 6]


HEAD = 'stamp,load_kg,q:a,q:b,z:s1,z:s2,z:s3'
COLUMNS = HEAD.split(',')


def both_readers(path):
    """(pyarrow's table or None, the row reader's table or its error) of every column."""
    fast = _parse_fast(path, COLUMNS, COLUMNS, set(COLUMNS))
    try:
        rows = _parse_rows(path, COLUMNS, COLUMNS, set(COLUMNS))
    except InputError as e:
        rows = str(e)
    return fast, rows


@pytest.mark.parametrize('value', [
    '1.5', '+1.5', ' 1.5', '1.5 ', '.5', '5.', '1e5', '1E-5', '-0', '00012', '-.5', '+.5e-3',
    '0.1234567890123456789012345', '1e-400', '4.9406564584124654e-324', '1_0', '\u0661\u0662',
    '1.5\x0b', '0x1p3', '1.5f', '1d5', 'nan', 'NaN', 'inf', '-Infinity', '1e400', '', 'NA',
    'e5', '1e', '.', '+-1', 'true',
])
def test_the_fast_reader_reads_a_field_as_float_or_leaves_it_to_the_rows(tmp_path, value):
    """A number pyarrow reads is float()'s to the bit; what it cannot read, the rows name."""
    path = tmp_path / 'one.csv'
    path.write_text(f'{HEAD}\n0,0,0.25,0.5,1,2,3\n0,0,0,0,{value},2,3\n', encoding='utf-8')
    fast, rows = both_readers(path)
    if fast is not None:
        assert not isinstance(rows, str), rows
        assert np.array_equal(fast[0], rows[0]) and np.array_equal(fast[1], rows[1])
        assert np.array_equal(np.signbit(fast[0]), np.signbit(rows[0]))
    try:
        assert np.array_equal(read_samples(path, JOINTS, SENSORS).readings, rows[0][:, 4:])
    except InputError as e:
        assert str(e) == rows


def test_the_fast_reader_agrees_with_the_rows_on_many_digits(tmp_path):
    """Shortest repr, 17 digits, 6 digits and exponents; a BOM, CR LF, no last line end."""
    rng = np.random.default_rng(3)
    values = rng.normal(size=(300, 7)) * 10.0 ** rng.integers(-30, 30, size=(300, 7))
    for k, (form, start, end, eol) in enumerate([('%r', '', '\n', '\n'),
                                                 ('%.17g', '\ufeff', '', '\r\n'),
                                                 ('%.6e', '', '\n', '\n')]):
        path = tmp_path / f'{k}.csv'
        lines = [HEAD] + [','.join(form % v for v in row) for row in values.tolist()]
        path.write_text(start + eol.join(lines) + end, encoding='utf-8', newline='')
        fast, rows = both_readers(path)
        assert fast is not None, form
        assert np.array_equal(fast[0], rows[0]) and np.array_equal(fast[1], rows[1])
        assert np.array_equal(read_samples(path, JOINTS, SENSORS, loads=False).readings,
                              rows[0][:, 4:])


@pytest.mark.parametrize('body', [
    '0,0,0,0,1,2,3\n\n0,0,0,0,1,2,3\n',       # a blank line: the rows number the lines
    '0,0,0,0,1,2,3\n,,,,,,\n',                 # a line of commas: skipped by the rows
    '0,0,0,0,1,2,3\n0,0,0,0,1,2\n',            # too few fields
    '0,0,0,0,1,2,3\n0,0,0,0,1,2,3,4\n',        # too many
    '0,0,0,0,1,2,3\n0,0,0,0,"1",2,3\n',        # quoted
    '0,0,0,0,1,2,3\r0,0,0,0,1,2,3\n',          # a lone CR
])
def test_files_the_fast_reader_leaves_to_the_rows(tmp_path, body):
    path = tmp_path / 'odd.csv'
    path.write_text(f'{HEAD}\n{body}', newline='')
    try:
        expected = read_samples(path, JOINTS, SENSORS)
    except InputError as e:
        expected = str(e)
    fast, rows = both_readers(path)
    if '"' not in body and '\r' not in body:
        assert fast is None
    if isinstance(expected, str):
        assert expected == rows
    else:
        assert np.array_equal(expected.readings, rows[0][:, 4:])
        assert np.array_equal(expected.file_rows(), rows[1])


@pytest.mark.parametrize('columns, row, message', [
    (',v:a,v:c', ',0,0', r'column v:c: no joint .c. \(no q:c column\)'),
    (',v:a', ',0', r'joint velocity columns for some joints only \(missing v:b\)'),
    (',a:a,a:b', ',0,0', 'a:<joint> columns without v:<joint>'),
    (',v:a,v:b', ',0,nan', r'row 3, column v:b: nan is not finite'),
    (',v:a,v:b,a:a,a:b', ',0,0,x,0', r"row 3, column a:a: not a number: 'x'"),
])
def test_bad_motion_columns_are_named(tmp_path, columns, row, message):
    path = tmp_path / 'bad.csv'
    good = '0,0,0,0,1,2,3' + ',0' * columns.count(',')
    path.write_text(f'{HEAD}{columns}\n{good}\n0,0,0,0,1,2,3{row}\n')
    with pytest.raises(InputError, match=message):
        read_samples(path, JOINTS, SENSORS)


def hidden_module(folder, name):
    """Make a folder to put first on PYTHONPATH in which `import name` fails, as if absent."""
    package = folder / name
    package.mkdir(parents=True)
    (package / '__init__.py').write_text(
        f'raise ModuleNotFoundError("No module named {name!r}", name={name!r})\n')
    return folder


def test_without_pyarrow_the_numbers_are_the_same_to_the_bit(tmp_path):
    """A ROS install has no pyarrow: the row reader's samples equal pyarrow's, bit for bit."""
    rng = np.random.default_rng(8)
    values = rng.normal(size=(200, 12)) * 10.0 ** rng.integers(-30, 30, size=(200, 12))
    values[3, 2] = -0.0
    head = ('stamp,load_kg,q:a,q:b,v:a,v:b,a:a,a:b,z:s1,z:s2,z:s3,Gewicht_\u00df')
    files = {}
    for k, (form, start, eol) in enumerate([('%r', '', '\n'), ('%.17g', '\ufeff', '\r\n'),
                                            ('%.6e', '', '\n')]):
        lines = [head] + [','.join(form % v for v in row) for row in values.tolist()]
        files[k] = tmp_path / f'{k}.csv'
        files[k].write_text(start + eol.join(lines) + eol, encoding='utf-8', newline='')
    quoted = tmp_path / 'quoted.csv'   # quoted fields, non-ASCII text: the rows either way
    quoted.write_text(f'{head}\n' + ''.join(
        ','.join(f'"{v!r}"' if c % 3 == 0 else repr(v) for c, v in enumerate(row[:-1]))
        + ',"Gr\u00f6\u00dfe, 1 kg"\n' for row in values[:20].tolist()), encoding='utf-8')
    files['quoted'] = quoted
    fields = ('stamp', 'positions', 'velocities', 'accelerations', 'readings')
    script = ('import sys\nimport numpy as np\n'
              'from torque_calib_ros.core.files import samples\n'
              'assert "pyarrow" not in sys.modules\n'
              'for path, out in zip(sys.argv[1::2], sys.argv[2::2]):\n'
              f'    s = samples.read_samples(path, {JOINTS!r}, {SENSORS!r}, loads=False)\n'
              f'    np.savez(out, **{{f: getattr(s, f) for f in {fields!r}}})\n'
              'print(samples._parse_fast(sys.argv[1], ["stamp"], ["stamp"], {"stamp"}))\n')
    argv = [x for k, path in files.items() for x in (str(path), str(tmp_path / f'{k}.npz'))]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(
        [str(hidden_module(tmp_path / 'hidden', 'pyarrow')), str(ROOT)]))
    done = subprocess.run([sys.executable, '-c', script, *argv], capture_output=True,
                          text=True, timeout=120, cwd=ROOT, env=env)
    assert done.returncode == 0 and done.stdout == 'None\n', done.stdout + done.stderr
    for k, path in files.items():
        if k != 'quoted':
            assert _parse_fast(path, head.split(','), ['stamp'], {'stamp'}) is not None
        mine = read_samples(path, JOINTS, SENSORS, loads=False)
        theirs = np.load(tmp_path / f'{k}.npz')
        for field in fields:
            a, b = getattr(mine, field), theirs[field]
            assert np.array_equal(a, b) and np.array_equal(np.signbit(a), np.signbit(b)), field
