"""The MuJoCo table-top simulator: scenes, scripted tasks, episodes, and nominalization."""
