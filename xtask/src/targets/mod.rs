//! The registry of reproduction targets (DESIGN.md, section 6), one module
//! per target, named after its id, in a module per chapter; what they share
//! is in [`common`].

pub mod app_a;
pub mod ch3;
pub mod ch4;
pub mod ch5;
pub mod ch6;
pub mod common;

use crate::reproduce::Target;

/// Every target, in report order.
pub fn registry() -> Vec<Box<dyn Target>> {
    vec![
        Box::new(ch3::t3_1::ClusterCounts(crate::reproduce::Reading::Thesis)),
        Box::new(ch3::t3_1::ClusterCounts(crate::reproduce::Reading::Author)),
        Box::new(ch3::f3_3::ClusterMap(crate::reproduce::Reading::Thesis)),
        Box::new(ch3::f3_3::ClusterMap(crate::reproduce::Reading::Author)),
        Box::new(ch3::t3_2::TaskReturns(crate::reproduce::Reading::Thesis)),
        Box::new(ch3::t3_2::TaskReturns(crate::reproduce::Reading::Author)),
        Box::new(ch4::f4_4::NAVIGATION),
        Box::new(ch4::f4_4::NAVIGATION_AUTHOR),
        Box::new(ch4::author::NAVIGATION_ABLATION),
        Box::new(ch4::f4_4::MOUNTAIN_CAR),
        Box::new(ch4::f4_4::MOUNTAIN_CAR_AUTHOR),
        Box::new(ch4::author::MOUNTAIN_CAR_ABLATION),
        Box::new(ch4::f4_5::PrimaryReplay(crate::reproduce::Reading::Thesis)),
        Box::new(ch4::f4_5::PrimaryReplay(crate::reproduce::Reading::Author)),
        Box::new(ch4::f4_8::ReplayTiming(crate::reproduce::Reading::Thesis)),
        Box::new(ch4::f4_8::ReplayTiming(crate::reproduce::Reading::Author)),
        Box::new(ch4::fair::FairComparison),
        Box::new(ch5::f5_2::SomGrowthBound),
        Box::new(ch5::f5_4::SomMaps(crate::reproduce::Reading::Thesis)),
        Box::new(ch5::f5_4::SomMaps(crate::reproduce::Reading::Author)),
        Box::new(ch5::f5_5::LearningCurves(crate::reproduce::Reading::Thesis)),
        Box::new(ch5::f5_5::LearningCurves(crate::reproduce::Reading::Author)),
        Box::new(ch5::f5_6::AdviceTrace(crate::reproduce::Reading::Thesis)),
        Box::new(ch5::f5_6::AdviceTrace(crate::reproduce::Reading::Author)),
        Box::new(ch5::f5_7::PerTask(crate::reproduce::Reading::Thesis)),
        Box::new(ch5::f5_7::PerTask(crate::reproduce::Reading::Author)),
        Box::new(ch5::f5_7_ablation::DivergenceAblation),
        Box::new(ch5::f5_8::PolicyReuseComparison(
            crate::reproduce::Reading::Thesis,
        )),
        Box::new(ch5::f5_8::PolicyReuseComparison(
            crate::reproduce::Reading::Author,
        )),
        Box::new(ch5::f5_9::SomScaling(crate::reproduce::Reading::Thesis)),
        Box::new(ch5::f5_9::SomScaling(crate::reproduce::Reading::Author)),
        Box::new(ch5::f5_11::RobotTransfer),
        Box::new(ch6::f6_1::SelfReplication),
        Box::new(ch6::h6_2::PrimesHeadline),
        Box::new(ch6::b6_3::EvolvedPriors),
        Box::new(app_a::fa2::Localization),
        Box::new(app_a::fa3::CirclePath),
        Box::new(app_a::fa4::CircleErrors),
        Box::new(app_a::fa5::HeadingConsensusRun),
        Box::new(app_a::fa6::MappingNavigation),
        Box::new(app_a::swarm_picture::SwarmPicture),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reproduce::{Mode, target::validate_cell_id};

    #[test]
    fn ids_are_unique_and_cells_valid() {
        let registry = registry();
        let mut ids: Vec<&str> = registry.iter().map(|t| t.id()).collect();
        ids.sort_unstable();
        ids.dedup();
        assert_eq!(ids.len(), registry.len(), "duplicate target id");
        for t in &registry {
            assert!(!t.title().is_empty());
            for mode in [Mode::Quick, Mode::Full] {
                let cells = t.cells(mode).expect("cells");
                assert!(!cells.is_empty(), "{} has no cells", t.id());
                for c in &cells {
                    assert_eq!(validate_cell_id(&c.id), Ok(()), "{}/{}", t.id(), c.id);
                }
            }
        }
    }
}
