"""
What a user sees, recorded as SHA-256 digests: a refactoring must leave every byte as it was.

Each case produces one output the way a user does: the bytes the running node publishes (an
in-process node in sim mode, a raw subscriber per topic), the messages of MCAP and SQLite bags,
``quat_ref increments`` CSV and npy files, a ``quat_ref allan --report`` and the runs table of
a campaign (its timing columns aside). The digests below were recorded on the tree before the
core's redesign; an output that changes on purpose must change its digest in the same commit,
with the reason in its message. A mismatch prints the new digest, so a reviewer sees which
output moved, never an updated expectation by accident.
"""

import csv
import hashlib
import io
import json
import os
from typing import Dict, List

import pytest
from quat_ref_node.cli import main as quat_ref
from quat_ref_node.formats.bags import bag_topic_keys, write_bag
from quat_ref_node.formats.ros_conversion import NavigationOutput
from quat_ref_node.parameters import read_params_file, resolve
from raw_run import LATCHED_KEYS, raw_run
from rosbags.rosbag2 import Reader

REPOSITORY = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIG = os.path.join(REPOSITORY, 'config')
T0_NS = 1_700_000_000_000_000_007
#: Enough ticks to cross the node's first block (FIRST_BLOCK_TICKS) into the next ones.
TICKS = 300

#: Short runs of the node and of bags: every model, with and without errors and navigation.
CASES: Dict[str, Dict[str, object]] = {
    'three_frequency': {'params_file': 'quat_ref.yaml'},
    'coning': {'params_file': 'coning.yaml', 'gravity': 0.0},
    'precession_tactical': {'params_file': 'precession.yaml', 'error_model': 'tactical',
                            'error_seed': 3, 'gravity': 9.80665},
    'three_frequency_imu': {'params_file': 'tactical_imu.yaml'},
    'navigation': {'params_file': 'navigation.yaml'},
    'navigation_consumer': {'params_file': 'navigation.yaml', 'error_model': 'consumer',
                            'error_seed': 11},
}

#: SHA-256 of each output, recorded before the redesign of the core.
DIGESTS = {
    'allan/report':
        '51061a8ee3be3cba22bca35066c0a33c904b805bf4691421a027241ae520a958',
    'bag/coning':
        '61caf70c76246733943aeac5c4999ae0844c70b8e3480a639c94129b6cb0557f',
    'bag/navigation':
        '13dbe17502dd2dd9a1d3aacd00d7562c09eb496496eb9da1d610367d82fb83d9',
    'bag/navigation_consumer':
        '109632fab43e1103a224c763637663bb3881427e881943a0ddc38802d389e384',
    'bag/precession_tactical':
        'e56ff5ad233ccc8cf9316cff07269b9b82423eea52478f6d607ab553ca254f4b',
    'bag/three_frequency':
        '4f2622386eef4851c5a37712a2fd3c1e72a62430436f0f20ad7e67589854954c',
    'bag/three_frequency_imu':
        'd38c720f73aaa4da3d5373f494e301c4551815039ba0d975f76842211e6865be',
    'campaign/runs':
        '88449a6b92d0f0dc920c459dee4785c60e4a30a4c8daa67cb3e347470130bac5',
    'increments/gravity_start.csv':
        'c27798c6773ef0dfe0f802fec960579cfdd95ccb1c9eb7081d9917175dcbbbe1',
    'increments/gravity_start.npy':
        'd619c888751532477d501fa1d16bdf954c5e842248804baadf65a2ea0456fd7d',
    'increments/navigation_errors.csv':
        'ea944f930cd3369b46c5bae43888bb03002866d792dc608284cdfeb102536abf',
    'increments/navigation_errors.npy':
        '5f42855cfbc5b673ecbaba4c2138e19470f82bdcf1bff42e14fde16ec17f6adf',
    'increments/plain.csv':
        'c1c21f929472d1357bcb8a4eb75a6f81fa2a7d16675dd83a52b5122ea31afbb2',
    'increments/plain.npy':
        'c654546935fd2f26e4f2ef585c9ea1368324f527b06871500417887b5fa4b6f8',
    'increments/tactical_imu.csv':
        'e33884cab84932276d249bd8ee0de4b5e9516be5228e539c7eeb07a5f54267fb',
    'increments/tactical_imu.npy':
        '3cca636e0d93a5e767c3e237e7bbcc1691bbd04c3a49d09d77b5df578b526e91',
    'node/coning/clock':
        '20e10f79d02f75257af6d6956c5d9a37d2b09b5c55c9a5efbaabd8bb962c2650',
    'node/coning/imu':
        'b325c7c4cb71ed25f944db9bfb79bdaa251f1972bb3e02da602733b8ea8959fb',
    'node/coning/model':
        '035920d059f520c8178141347484190c976582f77704f6733257672e1bc21ac5',
    'node/coning/orientation':
        'e34a05098189d3d8d83be25eb48edf0f02ca761e24b024118098d27b5dffb2cf',
    'node/coning/pose':
        '47b15b7bc15ca270e21ea5cbd927f62ad37d2c24720b905645897400f12d6e43',
    'node/coning/tf':
        '5d7bee0020b8a308962104f6b655953759eb8e6080e826229dd15367a8c3c8a2',
    'node/navigation/clock':
        '27251cab01466b1db09e27bddc61252164919a679eadd0907e7386d4b44f2019',
    'node/navigation/imu':
        '019356701bd774aab5e60c45fa94f02ed308df5fb74e5a5b21b5ce159be19a2d',
    'node/navigation/mag':
        'a362adf01a69379e488eea6395f6da5c66a160cd2d6fd98896d229d8f5c07555',
    'node/navigation/model':
        '95fafca15808da626f096e74d2ef1de49fc3c7815b91239fa672d76e4b0dc20a',
    'node/navigation/odometry':
        '2ebbe4c20841ae295bd28adec6eb08040d893618b95a9cb99952892459adda69',
    'node/navigation/orientation':
        '86389e371b5d09dee227c5ce7361f2af51a9ea0244f5dff0452e8b10a59f6401',
    'node/navigation/pose':
        '50201aa8fc979a0a16d71eda318c3e384b3f8878f0b615640ddb687158ba0736',
    'node/navigation/tf':
        'df3545ccba597e49c9fb1b1fe0a9459338a723aa34fc9419be009141b50acfce',
    'node/navigation/tf_static':
        'b5bda7161bac7838b86f775e140f5a1faf473211b63509adb5012f975bbd27a3',
    'node/navigation_consumer/clock':
        '27251cab01466b1db09e27bddc61252164919a679eadd0907e7386d4b44f2019',
    'node/navigation_consumer/imu':
        '0b02de28898be73a64df63098a6d7c742b19a70fbc983f573ec99253fda04631',
    'node/navigation_consumer/imu_bias':
        '55c2c320c902c8003c111d0b8a4ac1c38e37216b0cb93feddcc3d2c2f7a47fa7',
    'node/navigation_consumer/imu_model':
        '791aa748d958300cc7b181979ca85dd42ffbec535e8ecaf31a5bfaeec6e64211',
    'node/navigation_consumer/mag':
        'c7d59e9b3bee4d7b9d732bb534f7dfac6cb718b1b8f3e24d991568af66f0ada7',
    'node/navigation_consumer/mag_bias':
        '3e2ba6e5054f3259ea66bfad7d1e5bff26df9dcd7e8c97fe7baecc89a4917768',
    'node/navigation_consumer/model':
        '95fafca15808da626f096e74d2ef1de49fc3c7815b91239fa672d76e4b0dc20a',
    'node/navigation_consumer/odometry':
        '2ebbe4c20841ae295bd28adec6eb08040d893618b95a9cb99952892459adda69',
    'node/navigation_consumer/orientation':
        '86389e371b5d09dee227c5ce7361f2af51a9ea0244f5dff0452e8b10a59f6401',
    'node/navigation_consumer/pose':
        '50201aa8fc979a0a16d71eda318c3e384b3f8878f0b615640ddb687158ba0736',
    'node/navigation_consumer/tf':
        'df3545ccba597e49c9fb1b1fe0a9459338a723aa34fc9419be009141b50acfce',
    'node/navigation_consumer/tf_static':
        'b5bda7161bac7838b86f775e140f5a1faf473211b63509adb5012f975bbd27a3',
    'node/navigation_consumer/truth_imu':
        '019356701bd774aab5e60c45fa94f02ed308df5fb74e5a5b21b5ce159be19a2d',
    'node/navigation_consumer/truth_mag':
        'a362adf01a69379e488eea6395f6da5c66a160cd2d6fd98896d229d8f5c07555',
    'node/precession_tactical/clock':
        '27251cab01466b1db09e27bddc61252164919a679eadd0907e7386d4b44f2019',
    'node/precession_tactical/imu':
        'ee4265920e2a790146dd2d0eb3444ea6c16955cb6e5b7587a34286f211739d5f',
    'node/precession_tactical/imu_bias':
        '410487a2b88a7f7bed6d6482ee52a4b44831ee18a23246305d59b72d1e205915',
    'node/precession_tactical/imu_model':
        '6ffb3250e3c9e1673af2527760809b78227e116b7372d40a5cc57bda89431917',
    'node/precession_tactical/model':
        '5a377d5d8fa6bad52208736d178551987baa8fd876164c318b89976b90e9741c',
    'node/precession_tactical/orientation':
        '83c3f5f6c56042534e285b15d757cf2ca61b9e7a3bf630cc48eab56b9b684fce',
    'node/precession_tactical/pose':
        '71427f445a8f9f13b5cc0f6b3e7f2afe778819cf03c507651e6a4514977b5619',
    'node/precession_tactical/tf':
        'a06149e2769fd598159857e9467d82ca11ba3072136bfa16afde24bc47fccf6b',
    'node/precession_tactical/truth_imu':
        '8e7d5d2f0bf3259008cf782dac539862aa1858ef1ec82a932d4a12c5520e5386',
    'node/three_frequency/clock':
        '27251cab01466b1db09e27bddc61252164919a679eadd0907e7386d4b44f2019',
    'node/three_frequency/imu':
        '6991c8826d9623de6ca5451bbdd4fad658217bae9b5a5921b1ff9e0c537216ca',
    'node/three_frequency/model':
        '960da964fa276e9d6565cd7693194b7fb135eaaf1fa8e6434ef2e4aa80f5f102',
    'node/three_frequency/orientation':
        '94cbd3da30964e171ad11acc5fb60271a35419854d6089d174ad7fef26d73f25',
    'node/three_frequency/pose':
        '2f996a20c4502e09ea46c09b79f61f24369ddc6729270ca2b3e7536374c9b599',
    'node/three_frequency/tf':
        '16af0e753fc020139d41e2d18d2230aa1edc4d71eeca1340ce64f20faee890ba',
    'node/three_frequency_imu/clock':
        '2ef90f307f3f8110d4b3ea827d39d98a710daf64512fc611ffdadb9fd9a12490',
    'node/three_frequency_imu/imu':
        '790cffacdc9161158baec3422aefd3d3e8e17d627644a6a12787e59df92fb2f8',
    'node/three_frequency_imu/imu_bias':
        '79e8a4049e2eeeff2f20aac96c9e17c556f285b79967b9106a7f3a65b19de2cd',
    'node/three_frequency_imu/imu_model':
        '7e4656952ee9ef38c72b760509d57b0e0e579695cd109aee5448eccdb4a1107c',
    'node/three_frequency_imu/model':
        '9133e0100cb87f537c93831653023f1f6b2dc0ce66bb63618ba3f5e280a759ca',
    'node/three_frequency_imu/orientation':
        '3f11840b7fc7681faa9b875065f31d6e2c209a4c56eb91c0d77fb90248a972e9',
    'node/three_frequency_imu/pose':
        '7ffbff341e6b267f9f27a8e1f4b3d1f52bf4960a6c0d2672bb19e96ad6244a88',
    'node/three_frequency_imu/tf':
        '26c287a069e6f186ff9e48ac47a388f50a781ba84ca39274f53cb59c8adeb5fd',
    'node/three_frequency_imu/truth_imu':
        'b6dabe8100560e21609ff32d0e517a2af4590414ce24b57697771166646c2888',
}


def case_values(case: str) -> Dict[str, object]:
    """Return the parameter values of a case: its params file, then its own values."""
    values = dict(CASES[case])
    path = os.path.join(CONFIG, values.pop('params_file'))
    merged = read_params_file(path).values
    merged.update(values)
    return merged


def node_values(case: str) -> Dict[str, object]:
    """Return a case's values for a finite sim-mode run of the node at a fixed t0."""
    values = case_values(case)
    values.update(clock_mode='sim', rate_multiplier=0.0, start_time_ns=T0_NS,
                  duration=TICKS * float(values.get('dt', 0.01)), publish_tf=True,
                  qos_depth=1000)
    return values


def digest_of(chunks) -> str:
    """Return the SHA-256 of byte strings, each prefixed by its length."""
    sha = hashlib.sha256()
    for chunk in chunks:
        sha.update(len(chunk).to_bytes(8, 'little'))
        sha.update(chunk)
    return sha.hexdigest()


def check(digests: Dict[str, str]) -> None:
    """Compare outputs' digests with the recorded ones, listing every one that changed."""
    changed = {name: digest for name, digest in digests.items() if DIGESTS.get(name) != digest}
    assert not changed, (
        'outputs changed (if on purpose, record their new digests with the reason): '
        + ', '.join(f'{name!r}: {digest!r} (recorded {DIGESTS.get(name)!r})'
                    for name, digest in changed.items()))


def published_bytes(values: Dict[str, object]) -> Dict[str, List[bytes]]:
    """Run the node once to its end; return the bytes received per topic key."""
    config = resolve(values)
    keys = bag_topic_keys(config.errors.error_model != 'none', NavigationOutput.of(config))
    expected = {key: 1 if key in LATCHED_KEYS else TICKS if key in (
        'imu', 'mag', 'truth_imu', 'imu_bias', 'truth_mag', 'mag_bias') else TICKS + 1
        for key in keys}
    with raw_run(values, keys, expected) as (gyro, listener):
        assert set(gyro.topic_publishers) >= set(keys) - {'model', 'imu_model'}
        return listener.received


@pytest.mark.parametrize('case', CASES)
def test_node_bytes(case):
    """The node publishes, topic by topic, the bytes recorded for the case."""
    received = published_bytes(node_values(case))
    check({f'node/{case}/{key}': digest_of(received[key]) for key in sorted(received)})


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
@pytest.mark.parametrize('case', CASES)
def test_bag_messages(case, storage, tmp_path):
    """A bag holds the topics, QoS, log times and message bytes recorded for the case."""
    path = str(tmp_path / 'bag')
    values = case_values(case)
    values['duration'] = TICKS * float(values.get('dt', 0.01))
    write_bag(resolve(values), path, storage=storage, block_ticks=128)
    with Reader(path) as reader:
        connections = [f'{c.topic} {c.msgtype} {c.ext.offered_qos_profiles}'.encode()
                       for c in sorted(reader.connections, key=lambda c: c.topic)]
        messages = [f'{connection.topic} {timestamp}'.encode() + bytes(data)
                    for connection, timestamp, data in reader.messages()]
    check({f'bag/{case}': digest_of(connections + messages)})


INCREMENTS = {
    'plain': ['--k1', '0.048', '--k2', '0.012', '--k3', '0.012', '--dt', '0.1',
              '--count', '500'],
    'gravity_start': ['--params', 'quat_ref.yaml', '--start', '77', '--count', '400'],
    'tactical_imu': ['--params', 'tactical_imu.yaml', '--count', '700'],
    'navigation_errors': ['--params', 'navigation.yaml', '--error-model', 'consumer',
                          '--error-seed', '5', '--start', '3', '--count', '600'],
}


@pytest.mark.parametrize('file_format', ['csv', 'npy'])
@pytest.mark.parametrize('case', INCREMENTS)
def test_increments_files(case, file_format, tmp_path):
    """``quat_ref increments --out`` writes the file recorded for the case, byte for byte."""
    arguments = [os.path.join(CONFIG, argument) if argument.endswith('.yaml') else argument
                 for argument in INCREMENTS[case]]
    out = tmp_path / f'increments.{file_format}'
    assert quat_ref(['increments', *arguments, '--format', file_format, '--out', str(out)]) == 0
    check({f'increments/{case}.{file_format}': digest_of([out.read_bytes()])})


def test_allan_report(tmp_path):
    """``quat_ref allan --report`` of a run writes the report recorded, byte for byte."""
    out = tmp_path / 'allan.json'
    assert quat_ref(['allan', '--error-model', 'tactical', '--error-seed', '7', '--dt', '0.01',
                     '--duration', '200', '--gyro-markov-sigma', '1e-5',
                     '--gyro-markov-tau', '20', '--report', str(out)]) == 0
    check({'allan/report': digest_of([out.read_bytes()])})


#: Columns of the runs table that time the computation: they differ from run to run.
TIMING_COLUMNS = ('compute_s', 'ticks_per_s')


def test_campaign_runs_table(tmp_path):
    """A campaign's runs table, timing aside, holds the rows recorded, in their order."""
    campaign = tmp_path / 'campaign.yaml'
    campaign.write_text(json.dumps({
        'motions': [{'params_file': os.path.join(CONFIG, 'coning.yaml')},
                    {'params_file': os.path.join(CONFIG, 'quat_ref.yaml'), 'dt': 0.005}],
        'errors': ['tactical', {'name': 'white', 'error_model': 'custom',
                                'gyro': {'noise_density': 1.0e-4}}],
        'seeds': {'first': 4, 'count': 2},
        'durations': [0.5],
        'estimators': ['rotvec2', {'name': 'arw',
                                   'entry_point': 'montecarlo_estimator:make_estimator',
                                   'path': os.path.join(REPOSITORY, 'examples')}]}))
    out = tmp_path / 'results'
    assert quat_ref(['montecarlo', str(campaign), '--engine', 'processes', '--workers', '1',
                     '--format', 'csv', '--out', str(out)]) == 0
    with open(out / 'runs.csv', newline='') as stream:
        rows = list(csv.DictReader(stream))
    assert rows and all(name in rows[0] for name in TIMING_COLUMNS)
    table = io.StringIO()
    columns = [name for name in rows[0] if name not in TIMING_COLUMNS]
    writer = csv.writer(table)
    writer.writerow(columns)
    for row in rows:
        writer.writerow([row[name] for name in columns])
    check({'campaign/runs': digest_of([table.getvalue().encode()])})
