"""Counts in messages agree with their nouns (issue 26 saw "1 seeds" and "1 warnings")."""

from __future__ import annotations

from vtol_cosim.campaign.spec import Campaign
from vtol_cosim.wording import counted


def test_one_is_singular_and_every_other_count_plural():
    assert [counted(n, "seed") for n in (0, 1, 2)] == ["0 seeds", "1 seed", "2 seeds"]
    assert counted(3, "loss", "losses") == "3 losses"


def test_a_campaign_of_one_seed_says_one_seed():
    text = Campaign("simultaneous", 1, 210.0).describe()
    assert "1 flight (1 seed)" in text
