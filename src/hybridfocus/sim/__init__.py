"""hybridfocus.sim"""

# synthetic underwater survey (issue 4)
from .underwater import SEABED_TEXTURES, SURVEY_OBJECTS, SurveyConfig, SurveyFrame, UnderwaterSurvey, make_survey  # noqa: E402
