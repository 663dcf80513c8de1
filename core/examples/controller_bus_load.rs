//! The bus load of VESC and `ODrive` controllers streaming their status to
//! the main computer and taking a command back each period, by status rate:
//! `cargo run -p datcos-core --example controller_bus_load`.
#![allow(clippy::print_stdout)]

use datcos_core::can::bus_load::{DATCOS_BITRATE_BPS, MotorController, controller_bus_load};

fn main() {
    let traffic = [
        ("VESC STATUS + SET_CURRENT", MotorController::Vesc, 1),
        (
            "VESC STATUS, STATUS_5 + SET_CURRENT",
            MotorController::Vesc,
            2,
        ),
        (
            "ODrive encoder estimates, Iq + Set_Input_Torque",
            MotorController::Odrive,
            2,
        ),
    ];
    println!("| traffic | controllers | 1 kHz | 500 Hz | 200 Hz |");
    println!("|---|---|---|---|---|");
    for (name, controller, status_frames) in traffic {
        for controllers in [2, 4] {
            let cells: Vec<String> = [1000.0, 500.0, 200.0]
                .into_iter()
                .map(|hz| {
                    let load = controller_bus_load(
                        controller,
                        controllers,
                        status_frames,
                        hz,
                        DATCOS_BITRATE_BPS,
                    );
                    format!(
                        "{:.0} % ({:.0} % unstuffed)",
                        100.0 * load.utilisation,
                        100.0 * load.unstuffed_utilisation
                    )
                })
                .collect();
            println!("| {name} | {controllers} | {} |", cells.join(" | "));
        }
    }
}
