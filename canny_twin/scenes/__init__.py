"""What the robot meets: the force stick (chapter 3), furnished rooms and their maps (chapter 4),
the hallway, its people, the path follower and the passing runs (chapter 5). Imports the robot."""
