//! Rebuilds the server when the dashboard's build changes, so the files it
//! embeds are always the latest `web/dist`.

fn main() {
    println!("cargo:rerun-if-changed=../web/dist");
}
