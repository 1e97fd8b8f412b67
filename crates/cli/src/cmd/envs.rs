//! `crest-rl envs`.

use crate::CliError;
use crate::args::EnvsArgs;

pub fn run(a: EnvsArgs) -> Result<(), CliError> {
    let specs = crest_env::registry();
    if a.json {
        let v: Vec<serde_json::Value> = specs
            .iter()
            .map(|s| serde_json::json!({"id": s.id, "obs_dim": s.obs_dim, "action_dim": s.action_dim, "max_episode_steps": s.max_episode_steps}))
            .collect();
        println!("{}", serde_json::Value::Array(v));
    } else {
        println!("{:<28} {:>7} {:>10} {:>9}  summary", "id", "obs_dim", "action_dim", "max_steps");
        for s in specs {
            println!("{:<28} {:>7} {:>10} {:>9}  {}", s.id, s.obs_dim, s.action_dim, s.max_episode_steps, s.summary);
        }
        println!("\nBridged families (a Python worker process in the venv scripts/setup-python makes):");
        println!(
            "  {:<26} any Gymnasium env with a continuous action space, e.g. gym:Pendulum-v1, gym:HalfCheetah-v4",
            "gym:<Gymnasium id>"
        );
        println!(
            "  {:<26} real MetaDrive 0.4.3 with one of the MetaDrive-* ids above, e.g. metadrive:MetaDrive-Tut-Hard-v0",
            "metadrive:<id>"
        );
        println!(
            "\nDriving env config keys (MetaDrive's names; --set env.KEY=VALUE, dotted for nested ones, e.g. map_config.lane_num):\n  {}",
            crest_env::drive::DriveConfig::KEYS.join(", ")
        );
    }
    Ok(())
}
