//! The desktop studio (eframe/egui): mix classes, reseed, scrub, watch training.
//!
//! One file per panel; the panels reach the model only through `engine::Model`.

pub mod app;
pub mod engine;
pub mod export_dialog;
pub mod export_menu;
pub mod key_strip;
mod keys;
pub mod latent_plot;
pub mod mixer;
pub mod path_field;
pub mod player;
pub mod player_scene;
pub mod real_clips;
mod screenshot;
pub mod state;
pub mod training;

pub use app::StudioApp;
pub use state::{StudioOptions, Tab, UiState};

/// Opens the studio window and runs it until it is closed.
pub fn run(options: StudioOptions) -> Result<(), String> {
    let native = eframe::NativeOptions {
        viewport: eframe::egui::ViewportBuilder::default()
            .with_title("motion-studio")
            .with_inner_size([1280.0, 800.0]),
        renderer: eframe::Renderer::Wgpu,
        persist_window: options.screenshot.is_none(),
        ..Default::default()
    };
    eframe::run_native(
        "motion-studio",
        native,
        Box::new(move |cc| Ok(Box::new(StudioApp::new(cc, options)))),
    )
    .map_err(|e| format!("the studio window could not be opened: {e}"))
}
