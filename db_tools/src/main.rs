//! `tgrasp-db`: tools around the tactile experience database: build, inspect and verify the
//! file, and probe one simulated grasp. The commands are the `db_tools` library's; this
//! binary only parses the command line and reports an error.

use clap::{Parser, Subcommand};
use db_tools::{
    agreement, database, eval_adjust, explore, mesh, plan, probe, query, shapes, stability, sweep,
};
use std::process::ExitCode;

#[derive(Parser, Debug)]
#[command(
    name = "tgrasp-db",
    version,
    about = "Build, inspect and probe the tactile experience database"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand, Debug)]
enum Command {
    /// Run one simulated grasp (approach, guarded closure, tactile reading, grasp analysis)
    /// and print what came out.
    Probe(probe::ProbeArgs),
    /// Build the experience database from a config (uses every core, shows progress).
    Build(database::BuildArgs),
    /// Summarise a database file: format, build parameters, counts, contacts per entry.
    Inspect(database::InspectArgs),
    /// Fully check a database file: structure and checksum.
    Verify(database::VerifyArgs),
    /// Close the hand on an object with a pose error and query the database (Algorithm 1):
    /// the decision, the nearest distance, the chosen stable grasp and the adjustment.
    Query(query::QueryArgs),
    /// Random pose errors on primitives or novel objects: close, query, adjust, close again;
    /// report decisions, residual pose errors and force closure before and after.
    EvalAdjust(eval_adjust::EvalArgs),
    /// The same grasps (database perturbations and novel-object pose errors) run in the
    /// quasi-static analysis and in the dynamic world: the confusion matrix of quasi-static
    /// "stable" against the dynamic score, and their agreement.
    Agreement(agreement::AgreementArgs),
    /// The stability classifier's training data: grasps on the primitives (database grid and
    /// random errors off it, with and without the table) and optionally the shape library's
    /// training shapes (--library) and, held out, the five novel objects and optionally the
    /// novel evaluation set (--evaluation), each run in the dynamic world: the frame and the
    /// lift-and-shake score.
    StabilityData(stability::DataArgs),
    /// Train the stability classifier (cross-validated feature sets and SVM parameters, the
    /// threshold for the precision of "stable"), write the model file, and report its figures
    /// beside the analytic estimate's, per family on the held-out evaluation set.
    TrainStability(stability::TrainArgs),
    /// Grasp an object, explore the local geometry around the grasp with the exploration
    /// pattern, and fit the paper's quadratic patches to what the pads felt.
    Explore(explore::ExploreArgs),
    /// Plan grasps on an object with the eigengrasp planner (simulated annealing over hand
    /// pose, spread and closure; guarded closure and quasi-static analysis): the best K that
    /// hold, in the object frame.
    Plan(plan::PlanArgs),
    /// Write one of the project's own test meshes (a bottle of revolution, a torus, a bent
    /// box) as a Wavefront OBJ file in mm.
    Mesh(mesh::MeshArgs),
    /// Write shapes of the library (superquadrics, frusta, cones, tori, convex hulls, mugs,
    /// boxes with a lid or a stem, bottles) as OBJ files with a shapes.json index: seeded,
    /// the same on any machine.
    Shapes(shapes::ShapesArgs),
    /// Where adjustment pays: the trial loop in-process on the five novel objects, with and
    /// without adjustment, against the pose error's magnitude, the fingers' friction or the
    /// objects' mass; a JSON of the scores with 95% intervals and an SVG plot.
    Sweep(sweep::SweepArgs),
}

fn main() -> ExitCode {
    pipeline_process::end_quietly_on_broken_pipe();
    pipeline_process::private_files();
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Probe(args) => probe::run(&args),
        Command::Build(args) => database::build(&args),
        Command::Inspect(args) => database::inspect(&args),
        Command::Verify(args) => database::verify(&args),
        Command::Query(args) => query::query(&args),
        Command::EvalAdjust(args) => eval_adjust::eval_adjust(&args),
        Command::Agreement(args) => agreement::run(&args),
        Command::StabilityData(args) => stability::stability_data(&args),
        Command::TrainStability(args) => stability::train_stability(&args),
        Command::Explore(args) => explore::run(&args),
        Command::Plan(args) => plan::run(&args),
        Command::Mesh(args) => mesh::run(&args),
        Command::Shapes(args) => shapes::run(&args),
        Command::Sweep(args) => sweep::run(&args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("tgrasp-db: error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
