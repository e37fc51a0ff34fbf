mod cli;
mod closed_loop;
mod common;
mod physics;
