//! Figures (PNG and SVG) with plotters: the `prox-mc sim` counterparts of the paper's
//! Figs. 3-10 (`sim`), the distributions and sensitivities of a campaign (`campaign`),
//! a campaign's settled fractions against one parameter (`success`), the objective and
//! Pareto front of a gain search (`tune`), the ensemble traces of a campaign (`ensemble`).
//!
//! Text is drawn with ab_glyph from the DejaVu Sans font embedded by the `dejavu` crate
//! (registered once as "sans-serif"), so no system font library is needed and figures
//! look the same on every machine. Colours are the Okabe-Ito colour-blind-safe palette:
//! AFT is always blue, PD-H-infinity always vermillion, in every figure; the three
//! components of a vector are the controller's colour at three strengths.

mod campaign;
mod draw;
mod ensemble;
mod safety;
mod sim;
mod success;
mod tune;

pub use campaign::{CAMPAIGN_FIGURES, CampaignFigures, MAX_POINTS, campaign_figures};
pub use draw::{AFT_COLOUR, Drawn, FIGURE_PX, PD_COLOUR, colour};
pub use ensemble::{ENSEMBLE_FIGURES, EnsembleData, ensemble_figures};
pub use safety::{CLOSEST_FIGURE, SEPARATION_FIGURE, separation_figure};
pub use sim::{SIM_FIGURES, sim_figures};
pub use success::{
    Choice, MIN_SUCCESS_RUNS, SUCCESS_BINS, SUCCESS_FIGURE, SuccessBin, SuccessParameter, bin_count, success_bins,
    success_figure, success_parameter,
};
pub use tune::{TUNE_FIGURES, tune_figures};

#[cfg(test)]
mod tests {
    use super::draw::{AFT_COLOUR, colour, shade};
    use super::*;
    use crate::control::ControllerKind;
    use plotters::style::RGBColor;

    /// `--force` clears every figure an earlier command drew: each one is an output name.
    #[test]
    fn every_figure_is_a_known_output_file() {
        for stem in SIM_FIGURES.iter().chain(&CAMPAIGN_FIGURES).chain(&TUNE_FIGURES).chain(&ENSEMBLE_FIGURES) {
            for ext in ["png", "svg"] {
                let name = format!("{stem}.{ext}");
                assert!(crate::output::OUTPUT_FILES.contains(&name.as_str()), "{name}");
            }
        }
    }

    #[test]
    fn controller_colours_are_the_okabe_ito_pair_and_components_lighten() {
        assert_eq!(colour(ControllerKind::Aft), RGBColor(0, 114, 178));
        assert_eq!(colour(ControllerKind::PdHinf), RGBColor(213, 94, 0));
        let l = |c: RGBColor| u32::from(c.0) + u32::from(c.1) + u32::from(c.2);
        assert!(l(shade(AFT_COLOUR, 0)) < l(shade(AFT_COLOUR, 1)) && l(shade(AFT_COLOUR, 1)) < l(shade(AFT_COLOUR, 2)));
    }
}
