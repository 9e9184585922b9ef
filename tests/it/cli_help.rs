//! Every argument of every subcommand has help text, and the main commands show examples:
//! walks the clap command tree (`clap::CommandFactory`), so a new flag without a doc
//! comment fails here.

use clap::{CommandFactory, Parser};
use flockd::cli::Cli;

/// `(command path, argument id)` of every argument without help, below `cmd`.
fn missing_help(cmd: &clap::Command, path: &str, out: &mut Vec<String>) {
    for arg in cmd.get_arguments() {
        let id = arg.get_id().as_str();
        if id == "help" || id == "version" {
            continue;
        }
        let has_help = arg
            .get_help()
            .is_some_and(|h| !h.to_string().trim().is_empty())
            || arg
                .get_long_help()
                .is_some_and(|h| !h.to_string().trim().is_empty());
        if !has_help {
            out.push(format!("{path} {id}"));
        }
    }
    for sub in cmd.get_subcommands() {
        if sub.get_name() == "help" {
            continue;
        }
        missing_help(sub, &format!("{path} {}", sub.get_name()), out);
    }
}

#[test]
fn every_argument_of_every_command_has_help() {
    let cmd = Cli::command();
    let mut missing = Vec::new();
    missing_help(&cmd, "flockd", &mut missing);
    assert!(missing.is_empty(), "arguments without help: {missing:#?}");
}

#[test]
fn the_main_commands_show_examples() {
    let cmd = Cli::command();
    for name in ["sim", "fly", "ctl", "check", "flock", "bench"] {
        let sub = cmd.find_subcommand(name).expect(name);
        let after = sub
            .get_after_help()
            .map(|h| h.to_string())
            .unwrap_or_default();
        assert!(
            after.contains("Examples") && after.contains(&format!("flockd {name}")),
            "{name}: {after}"
        );
    }
}

#[test]
fn renamed_flags_keep_their_old_names() {
    let check = Cli::try_parse_from([
        "flockd",
        "sim-check",
        "--circle-s",
        "2",
        "--max-rms-m",
        "0.1",
        "--bench-s",
        "1",
    ]);
    assert!(check.is_ok(), "{check:?}");
    let new = Cli::try_parse_from([
        "flockd",
        "sim-check",
        "--circle-duration",
        "2",
        "--max-rms",
        "0.1",
        "--bench-duration",
        "1",
    ]);
    assert!(new.is_ok(), "{new:?}");
}

#[test]
fn ctl_socket_help_names_the_fallback_path() {
    let cmd = Cli::command();
    let ctl = cmd.find_subcommand("ctl").unwrap();
    let socket = ctl
        .get_arguments()
        .find(|a| a.get_id() == "socket")
        .unwrap();
    let help = socket.get_help().unwrap().to_string();
    assert!(help.contains("/tmp/flockd-<uid>/flockd.sock"), "{help}");
    assert!(help.contains("XDG_RUNTIME_DIR"), "{help}");
}
