//! The controller (`Cycle` + `HsrCan`) and the simulated HSR node over the virtual bus, under
//! each injected fault (`vbus_faults/cases.rs`, which the firmware runs on the Cortex-M too):
//! one test per case.

#[path = "vbus_faults/cases.rs"]
mod cases;
mod common;

macro_rules! host_tests {
    ($($name:ident),* $(,)?) => {
        $(
            #[test]
            fn $name() {
                cases::$name()
            }
        )*

        /// Every case of `cases::ALL` has its test here, and no other.
        #[test]
        fn every_case_runs_on_the_host() {
            let here = [$(stringify!($name)),*];
            let all: Vec<&str> = cases::ALL.iter().map(|(n, _)| *n).collect();
            assert_eq!(here.as_slice(), all.as_slice());
        }
    };
}

host_tests!(
    commands_go_out_and_states_come_back,
    dropped_commands_make_the_robot_stop_by_itself,
    lost_states_give_a_safe_stop_within_four_ticks,
    random_drops_are_counted_by_the_sequence_counters,
    delays_are_tolerated_until_the_state_is_too_old,
    reordered_frames_are_rejected_as_stale,
    error_frames_are_counted_and_do_not_stop_by_themselves,
    bus_off_stops_in_the_same_tick_and_the_robot_stops_by_itself,
    robot_estop_latches_on_both_sides,
    controller_estop_request_stops_the_robot,
    the_prepared_estop_frame_stops_the_robot_without_the_driver,
    a_drive_fault_stops_within_one_tick_of_its_frame,
    malformed_and_replayed_frames_are_rejected,
    a_flood_of_100_junk_frames_a_tick_is_drained_and_the_states_stay_fresh,
    a_flood_that_never_drains_ages_the_states_until_the_robot_stops,
);
