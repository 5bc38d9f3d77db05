//! What the report tests share: the shipped certificates with their scenarios, a source
//! comparison of the planner dataset, and a short closed-loop validation.

#![allow(dead_code)]

use std::path::{Path, PathBuf};

use playsafe_certify::closed_loop::{initial_states, run_all, summarize, RunOptions, Summary};
use playsafe_certify::compare::{compare_source, SourceStats};
use playsafe_certify::{read_certificate, Certificate, CertifyOptions};
use playsafe_plants::Scenario;

/// The repository root.
pub fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// One shipped certificate with everything a full report shows.
pub struct Fixture {
    pub cert_path: PathBuf,
    pub certificate: Certificate,
    pub scenario: Scenario,
    pub verdict: String,
    pub check_seconds: f64,
    pub sources: Vec<SourceStats>,
    pub validation: Option<Summary>,
    /// The sampled-data certificate's disturbance search (figure 5), usually none.
    pub disturbance: Option<playsafe_report::DisturbanceCurve>,
}

/// The certificate and scenario of shipped scenario `name`, with the checker's verdict.
pub fn shipped(name: &str) -> Fixture {
    let repo = repo();
    let cert_path = repo.join(format!("certificates/{name}.cert.json"));
    let certificate = read_certificate(&cert_path).unwrap();
    let scenario = Scenario::resolve(&certificate.scenario.name, &repo.join("datasets")).unwrap();
    let started = std::time::Instant::now();
    let opts = playsafe_check::CheckOptions {
        data_root: Some(repo.clone()),
        scenario: playsafe_check::ScenarioSource::Folder(repo.join("datasets")),
    };
    let verdict = playsafe_check::check_file(&cert_path, &opts).to_string();
    Fixture {
        cert_path,
        certificate,
        scenario,
        verdict,
        check_seconds: started.elapsed().as_secs_f64(),
        sources: Vec::new(),
        validation: None,
        disturbance: None,
    }
}

/// [`shipped`] plus the planner dataset's source comparison and 8 closed-loop runs.
pub fn full(name: &str) -> Fixture {
    let mut f = shipped(name);
    let data = repo().join(format!("datasets/{name}/planner/{name}.mcap"));
    f.sources = vec![compare_source(&f.scenario, &[data], &CertifyOptions::default()).unwrap()];
    let states = initial_states(&f.certificate, &f.scenario, 8, 7);
    let runs = run_all(
        &f.certificate,
        &f.scenario,
        &states,
        &RunOptions::default(),
        &|| {},
    );
    f.validation = Some(summarize(&runs));
    f
}

impl Fixture {
    /// The report's input.
    pub fn input(&self) -> playsafe_report::ReportInput<'_> {
        playsafe_report::ReportInput {
            certificate: &self.certificate,
            cert_path: &self.cert_path,
            scenario: &self.scenario,
            verdict: &self.verdict,
            check_seconds: self.check_seconds,
            sources: &self.sources,
            validation: self.validation.as_ref(),
            disturbance: self.disturbance.as_ref(),
        }
    }
}
