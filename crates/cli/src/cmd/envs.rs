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
    }
    Ok(())
}
