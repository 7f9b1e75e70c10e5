"""The ground station against the simulated vehicle through a faulty link: duplication and reordering, loss,
outages, a second ground station. After any failure the error says what the vehicle holds, and that is true."""
from __future__ import annotations

import threading

import pytest

from fault_proxy import DOWN, FaultProxy
from gcs_planner import link
from gcs_planner.link import LinkError, VehicleHolds
from mavlink_mission.autopilots import ARDUPLANE, PX4_FIXED_WING
from mavlink_mission.geodesy import EnuOrigin
from sitl_bridge.vehicle import SimulatedVehicle, VehicleConfig
from test_link_fakes import waypoints

pytestmark = pytest.mark.timeout(300)
HOME = EnuOrigin(47.397742, 8.545594, 488.0)
FAST = {"ack_timeout_s": 0.3, "item_timeout_s": 0.1}


def _vehicle(autopilot=ARDUPLANE, **kw) -> SimulatedVehicle:
    return SimulatedVehicle(VehicleConfig(home=HOME, endpoints=("udpin:127.0.0.1:0",), speedup=1.0,
                                          autopilot=autopilot, **kw))


def _holds(vehicle: SimulatedVehicle, items) -> bool:
    """The vehicle's store is ``items`` as its autopilot stores them (the truth, read from the vehicle itself)."""
    model = vehicle.config.autopilot
    stored = list(vehicle.mission_items)
    if model.home_at_seq0:
        stored = stored[1:]
    expected = model.stored_mission(items)
    return link.first_difference(expected, [item.__class__(**{**item.__dict__, "seq": i})
                                            for i, item in enumerate(stored)],
                                 centimetre_altitude=model is ARDUPLANE) is None


@pytest.mark.slow
@pytest.mark.parametrize("count, seed", [(100, 1)])
def test_duplication_and_reordering_neither_break_an_upload_nor_make_traffic_grow(count, seed):
    """20 % of the datagrams duplicated, 20 % delayed by 0-200 ms (the bench runs 100 and 500 items, 20 seeds)."""
    items = waypoints(count)
    with _vehicle() as vehicle, \
            FaultProxy(vehicle.local_ports[0], duplicate=0.2, delay_s=(0.0, 0.2), delayed=0.2, seed=seed) as proxy, \
            link.connect(proxy.url, timeout_s=10) as gcs:
        result = gcs.upload_and_verify(items)
        assert _holds(vehicle, items)
    assert proxy.duplicated["up"] > 0.1 * count and proxy.duplicated["down"] > 0.1 * count
    # three transfers (the old mission, the upload, the read-back) of about two messages an item each way
    assert proxy.received["up"] < 3 * 1.6 * (count + 1) + 100
    assert result.upload.ignored_requests > 0


def test_a_lost_link_just_after_the_last_item_is_reported_as_unknown_and_after_it_the_truth():
    items = waypoints(30)
    with _vehicle() as vehicle, FaultProxy(vehicle.local_ports[0]) as proxy, \
            link.connect(proxy.url, timeout_s=10, **FAST) as gcs:
        uploading = threading.Event()
        gcs_upload = gcs.upload_mission

        def watched(*args, **kwargs):
            uploading.set()
            return gcs_upload(*args, **kwargs)

        gcs.upload_mission = watched
        def outage(direction, types):
            if uploading.is_set() and direction == DOWN and "MISSION_ACK" in types:
                uploading.clear()  # once
                proxy.cut()

        proxy.watch(outage)
        with pytest.raises(LinkError) as caught:
            gcs.upload_and_verify(items)
        assert caught.value.holds is VehicleHolds.UNKNOWN and "unknown: link lost" in str(caught.value)
        assert caught.value.exit_code == 8
        assert _holds(vehicle, items)  # the truth: it holds the new mission; we could not know it
        # the link comes back: the same upload now verifies, and a read-back says what the vehicle holds
        proxy.restore()
        gcs.upload_mission = gcs_upload
        assert gcs.upload_and_verify(items).previous.items  # read first: the new mission, which it then held


def test_a_link_lost_for_a_while_after_the_last_item_ends_verified():
    """The final MISSION_ACK and the link with it are lost for 1 s: the upload times out, but the read-back of
    what the vehicle holds matches what was sent, so it is a verified upload."""
    items = waypoints(20)
    with _vehicle() as vehicle, FaultProxy(vehicle.local_ports[0]) as proxy, \
            link.connect(proxy.url, timeout_s=10, **FAST) as gcs:
        state = {"uploading": False}
        gcs_upload = gcs.upload_mission

        def watched(*args, **kwargs):
            state["uploading"] = True
            return gcs_upload(*args, **kwargs)

        def outage(direction, types):
            if state["uploading"] and direction == DOWN and "MISSION_ACK" in types:
                state["uploading"] = False
                proxy.cut()
                threading.Timer(1.0, proxy.restore).start()

        gcs.upload_mission = watched
        proxy.watch(outage)
        result = gcs.upload_and_verify(items)
    assert _holds(vehicle, items) and len(result.downloaded.items) == len(items)


def test_a_refused_upload_says_the_vehicle_still_holds_its_previous_mission():
    old, new = waypoints(3), waypoints(8, lat0=473980000)
    with _vehicle(mission_capacity=6) as vehicle, link.connect(f"udpout:127.0.0.1:{vehicle.local_ports[0]}",
                                                               timeout_s=10) as gcs:
        gcs.upload_and_verify(old)
        with pytest.raises(link.MissionRejected, match="NO_SPACE.*vehicle still holds its previous mission") as caught:
            gcs.upload_and_verify(new)
    assert caught.value.holds is VehicleHolds.PREVIOUS and caught.value.exit_code == 5
    assert _holds(vehicle, old)


@pytest.mark.parametrize("autopilot", [ARDUPLANE, PX4_FIXED_WING])
def test_two_ground_stations_at_once_end_truthfully(autopilot):
    """Two ground stations (other ids, or the same ids from two addresses) upload different missions at the same
    moment: the vehicle ends with one of them or the old one, and each ground station's verdict is true."""
    old = waypoints(5)
    missions = [waypoints(40, lat0=473980000), waypoints(60, lat0=473990000)]
    for ids in ((255, 254), (255, 255)):
        with _vehicle(autopilot) as vehicle:
            url = f"udpout:127.0.0.1:{vehicle.local_ports[0]}"
            with link.connect(url, timeout_s=10) as gcs:
                gcs.upload_and_verify(old)
            outcomes: list[object] = [None, None]

            def upload(k: int) -> None:
                with link.connect(url, timeout_s=10, source_system=ids[k], **FAST) as gcs:
                    try:
                        outcomes[k] = gcs.upload_and_verify(missions[k])
                    except LinkError as exc:
                        outcomes[k] = exc

            threads = [threading.Thread(target=upload, args=(k,)) for k in (0, 1)]
            for t in threads:
                t.start()
            for t in threads:
                t.join(120)
            final = [m for m in [old] + missions if _holds(vehicle, m)]
            assert len(final) == 1, "the vehicle holds a mix"
            for k, outcome in enumerate(outcomes):
                if isinstance(outcome, link.VerifiedUpload):
                    assert final[0] is missions[k] or final[0] is missions[1 - k]  # verified, then the other won
                else:
                    assert isinstance(outcome, LinkError), outcome
                    truth = {id(old): (VehicleHolds.PREVIOUS,), id(missions[k]): (VehicleHolds.NEW_UNVERIFIED,),
                             id(missions[1 - k]): (VehicleHolds.NEITHER,)}[id(final[0])]
                    assert outcome.holds in truth + (VehicleHolds.UNKNOWN, None), (ids, k, str(outcome))


def test_a_read_back_waits_out_a_silence_longer_than_qgcs_six_quarter_seconds():
    """3 s without any answer in the middle of a download: QGroundControl's 6 x 0.25 s would give up; the
    read-back asks again every 0.25 s until 9 s of silence, and completes."""
    items = waypoints(40)
    with _vehicle() as vehicle, FaultProxy(vehicle.local_ports[0]) as proxy, \
            link.connect(proxy.url, timeout_s=10) as gcs:
        gcs.upload_mission(items)
        seen = {"items": 0}

        def outage(direction, types):
            if direction == DOWN and "MISSION_ITEM_INT" in types:
                seen["items"] += 1
                if seen["items"] == 10:
                    proxy.cut()
                    threading.Timer(3.0, proxy.restore).start()

        proxy.watch(outage)
        downloaded = gcs.download()
    assert len(downloaded.items) == len(items) and downloaded.item_retries >= 8
