"""The client's pieces that need no game server: key files, names, and World messages read back."""

from __future__ import annotations

import stat

import pytest
from catchwater_msgs.msg import Part, World

from catchwater_game.players.client import ClientError, KeyStore, check_name, node_name_for, world_from_msg
from catchwater_model.parts import CATALOGUE


def test_a_player_key_is_created_once_private_and_read_back_the_same(tmp_path):
    store = KeyStore(tmp_path)
    first = store.load_or_create("alice")
    assert stat.S_IMODE(store.path("alice").stat().st_mode) == 0o600
    assert KeyStore(tmp_path).load_or_create("alice").public == first.public
    assert store.load_or_create("bob").public != first.public


def test_a_corrupt_key_file_is_a_clear_error_not_a_new_identity(tmp_path):
    store = KeyStore(tmp_path)
    store.load_or_create("alice")
    store.path("alice").write_text("not hex\n")
    with pytest.raises(ClientError, match="corrupt"):
        store.load_or_create("alice")


@pytest.mark.parametrize("name", ["", "a" * 33, "../etc", "al ice", "é", "alice\n"])
def test_names_the_server_would_refuse_are_refused_before_touching_the_disk(tmp_path, name):
    with pytest.raises(ClientError, match="1-32 letters"):
        KeyStore(tmp_path).load_or_create(name)
    assert not (tmp_path / "players").exists()


def test_player_names_make_valid_node_names():
    assert check_name("red-team_2") == "red-team_2"
    assert node_name_for("red-team_2", "bot") == "bot_red_team_2"


def test_a_world_message_reads_back_with_its_links_recomputed():

    # An elbow (arms +z, +x at orientation 0) under a straight: the elbow's +z arm meets the straight's -z.
    msg = World(revision=7, size=[3, 3, 3])
    msg.parts = [
        Part(id=4, type=CATALOGUE["elbow"].code, cell=[1, 1, 0], orientation=0, owner=2),
        Part(id=9, type=CATALOGUE["straight"].code, cell=[1, 1, 1], orientation=0, owner=3),
    ]
    world = world_from_msg(msg)
    assert world.revision == 7 and world.size == (3, 3, 3)
    assert [tuple(link) for link in world.links()] == [(4, 0, 9, 1)]
    assert world.part_at((1, 1, 0)).owner == 2 and world.next_part_id == 10
