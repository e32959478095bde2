"""The MuJoCo table-top simulator: scenes, scripted tasks and episodes."""
