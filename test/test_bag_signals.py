"""
``quat_ref bag`` stopped from outside: SIGINT finalizes the bag, kill -9 leaves ``OUT.part``.

Each test starts a long ``quat_ref bag`` in a subprocess, waits until it has written a few
megabytes, then signals it. Nothing depends on timing: the writer keeps writing until it is
signalled, and after kill -9 only what is surely on disk is read (the complete records within
the first megabytes; the last record may be torn).
"""

import io
import os
import signal
import struct
import subprocess
import sys
import time

from child_process import child_report
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Channel, Message
from mcap.stream_reader import StreamReader
import pytest
from quat_ref_node.formats.bag_storage import MAGIC
from quat_ref_node.formats.bags import BagError, BagReader
import yaml

QUAT_REF = os.path.join(os.path.dirname(sys.executable), 'quat_ref')
DT_NS = 10_000_000
#: Enough model time that the writer is still busy when signalled (it never gets there).
COMMAND = ['bag', '--dt', '0.01', '--duration', '10000000']
#: Bytes written before the signal: several MCAP chunks.
WRITTEN = 4 << 20
#: Generous: the interpreter starts and imports numpy and rosbags first, on a loaded machine.
START_TIMEOUT = 120.0


def start_writer(out: str) -> subprocess.Popen:
    """Start ``quat_ref bag --out OUT`` and return once its staging file has WRITTEN bytes."""
    process = subprocess.Popen([QUAT_REF, *COMMAND, '--out', out], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    name = os.path.basename(out)
    staged = os.path.join(out + '.part', name, name + '.mcap')
    deadline = time.monotonic() + START_TIMEOUT
    while not (os.path.exists(staged) and os.path.getsize(staged) > WRITTEN):
        if process.poll() is not None or time.monotonic() > deadline:
            process.kill()
            _, stderr = process.communicate()
            raise AssertionError(f'the writer did not start: {child_report(process, stderr)}')
        time.sleep(0.005)  # polling interval of the condition above, not a synchronization
    return process


def complete_records(path: str, size: int) -> bytes:
    """Return the first ``size`` bytes of an MCAP file, cut after its last complete record."""
    with open(path, 'rb') as stream:
        data = stream.read(size)
    end = len(MAGIC)
    while end + 9 <= len(data):  # opcode (1 byte) and length (8 bytes), then the body
        record_end = end + 9 + struct.unpack_from('<Q', data, end + 1)[0]
        if record_end > len(data):
            break
        end = record_end
    return data[:end]


@pytest.mark.parametrize('number', [signal.SIGINT, signal.SIGTERM])
def test_signal_finalizes_a_readable_bag(tmp_path, number):
    """The bag ends at a tick boundary, with metadata, readable by rosbags and mcap."""
    out = str(tmp_path / 'stopped')
    process = start_writer(out)
    process.send_signal(number)
    stdout, stderr = process.communicate(timeout=120)
    assert process.returncode == 128 + number, child_report(process, stderr)
    assert f'stopped by signal {int(number)}' in stderr and 'finalized' in stderr
    assert not os.path.exists(out + '.part')
    with open(os.path.join(out, 'metadata.yaml'), encoding='utf-8') as stream:
        metadata = yaml.safe_load(stream)['rosbag2_bagfile_information']
    with BagReader(out) as reader:
        topics = reader.topics()
        stamps = [stamp for stamp, _ in reader.messages('/imu/data_raw')]
    ticks = len(stamps)
    assert ticks > 1000
    assert stamps == [n * DT_NS for n in range(1, ticks + 1)]
    assert {name: topic.count for name, topic in topics.items()} == {
        '/quat_ref/model': 1, '/clock': ticks + 1, '/imu/data_raw': ticks,
        '/truth/orientation': ticks + 1, '/truth/pose': ticks + 1, '/tf': ticks + 1}
    assert metadata['message_count'] == 5 + 5 * ticks
    assert f'{ticks} ticks' in stdout
    with open(os.path.join(out, 'stopped.mcap'), 'rb') as stream:
        summary = make_reader(stream, validate_crcs=True).get_summary()
    assert summary.statistics.message_count == 5 + 5 * ticks


def test_kill_leaves_only_the_staging_folder(tmp_path):
    """After kill -9: no OUT; OUT.part holds an MCAP without summary whose chunks decode."""
    out = str(tmp_path / 'killed')
    process = start_writer(out)
    process.kill()
    process.communicate(timeout=120)
    assert process.returncode == -signal.SIGKILL
    assert not os.path.exists(out)
    staged = os.path.join(out + '.part', 'killed')
    assert os.listdir(staged) == ['killed.mcap']  # no metadata.yaml
    with pytest.raises(BagError, match='cannot read'):
        BagReader(staged)
    stamps = []
    topics = {}
    # At least WRITTEN bytes were on disk when it was killed: their complete records decode.
    data = complete_records(os.path.join(staged, 'killed.mcap'), WRITTEN)
    with pytest.raises(EndOfFile):  # no footer: the records stop
        for record in StreamReader(io.BytesIO(data)).records:
            if isinstance(record, Channel):
                topics[record.id] = record.topic
            elif isinstance(record, Message) and topics[record.channel_id] == '/imu/data_raw':
                stamps.append(record.log_time)
    assert len(stamps) > 1000
    assert stamps == [n * DT_NS for n in range(1, len(stamps) + 1)]
    again = subprocess.run([QUAT_REF, *COMMAND, '--out', out], capture_output=True, text=True,
                           timeout=120)
    assert again.returncode == 2, child_report(again)
    assert '.part exists' in again.stderr and 'delete it' in again.stderr
